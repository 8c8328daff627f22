/* link.h — DTRAS link protocol v2 (docs/link-protocol.md): message layouts, frame encoding
 * and the push decoder. Portable C (host and AVR): no hardware, no allocation, no clocks.
 * Mirrors src/link/ (message.rs, decoder.rs); tests/data/link_frames.txt is the shared
 * contract both must satisfy. */
#ifndef DTRAS_LINK_H
#define DTRAS_LINK_H
#include <stdint.h>
#include <stddef.h>

#define LINK_PROTOCOL_VERSION 2u
#define LINK_ARM_MAGIC 0xA55Au
#define LINK_MAX_BODY 64u                 /* decoded body: type|seq|payload|crc */
#define LINK_MAX_RUN (LINK_MAX_BODY + 2u) /* encoded bytes kept before a delimiter */
#define LINK_MAX_FRAME (LINK_MAX_BODY + 2u) /* encoded frame incl. delimiter (as Rust MAX_FRAME) */

enum link_type {
    LINK_HELLO = 0x01,
    LINK_SET_DUTIES = 0x02,
    LINK_ARM = 0x03,
    LINK_DISARM = 0x04,
    LINK_HEARTBEAT = 0x05,
    LINK_HELLO_ACK = 0x81,
    LINK_TELEMETRY = 0x82,
    LINK_STATUS = 0x83,
};

/* Status bits (Telemetry.status, Status.status). */
#define ST_ARMED 0x01u
#define ST_IMU_FRESH 0x02u
#define ST_CLAMPED 0x04u
/* Fault bits. */
#define FLT_WATCHDOG 0x01u
#define FLT_BAD_FRAME 0x02u
#define FLT_ARM_REFUSED 0x04u
#define FLT_IMU_TIMEOUT 0x08u

typedef struct {
    uint32_t mcu_time_us;
    int32_t enc_pitch, enc_yaw;
    int16_t gyro[3], accel[3], mag[3];
    uint16_t duty_echo[4];
    uint8_t status, faults, cmd_echo;
} link_telemetry_t;

typedef struct {
    uint8_t type;
    union {
        uint8_t version;                 /* Hello */
        uint16_t duties[4];              /* SetDuties, 0.01 % */
        uint16_t magic;                  /* Arm */
        uint16_t pc_time_ms;             /* Heartbeat */
        struct { uint8_t version; uint16_t duty_ceiling, telemetry_hz; } hello_ack;
        link_telemetry_t telemetry;
        struct { uint8_t status, faults, echo_type; } status;
    } u;
} link_msg_t;

/* Payload length of a type, or -1 for an unknown type. */
int link_payload_len(uint8_t type);

/* Encode msg with seq as COBS(body) 0x00 into out (LINK_MAX_FRAME bytes). Returns the frame
 * length including the delimiter, or 0 for an unknown type. */
size_t link_encode_frame(const link_msg_t *msg, uint8_t seq, uint8_t out[LINK_MAX_FRAME]);

/* Parse a CRC-checked body; 1 on success, 0 if the type is unknown or the length wrong. */
int link_parse_body(const uint8_t *body, size_t n, uint8_t *seq, link_msg_t *msg);

typedef struct {
    uint32_t frames_ok, crc_errors, malformed, dropped, ignored;
} link_stats_t;

/* What a delimiter produced. */
enum link_outcome {
    LINK_NONE = 0,     /* not a delimiter, or an empty frame (lone 0x00): nothing counted */
    LINK_MSG,          /* a valid message in *msg */
    LINK_CRC_ERROR,    /* COBS fine, CRC wrong */
    LINK_MALFORMED,    /* bad COBS, run or body too long, body < 4 bytes, known type, wrong length */
    LINK_IGNORED,      /* unknown type with a good CRC: ignored, not an error */
};

typedef struct {
    uint8_t buf[LINK_MAX_RUN];
    uint8_t len;
    uint8_t overflow;
    uint8_t have_seq, last_seq;
    link_stats_t stats;
} link_decoder_t;

void link_decoder_init(link_decoder_t *d);
/* Push one byte. On a delimiter, returns the outcome of the frame it ends (and fills *seq,
 * *msg for LINK_MSG); LINK_NONE otherwise. */
enum link_outcome link_decoder_push(link_decoder_t *d, uint8_t b, uint8_t *seq, link_msg_t *msg);

#endif
