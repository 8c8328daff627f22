/* rig.h — the MCU side of link protocol v2: handshake, arming with the magic, duty ceiling,
 * 100 ms command watchdog, fault bits, telemetry schedule (docs/link-protocol.md, "MCU
 * behaviour in detail"). Portable C: the caller passes the time and the sensor readings in
 * and takes frames and output duties out, so all of it runs in the host unit tests.
 * Must not touch hardware, allocate, or block. */
#ifndef DTRAS_RIG_H
#define DTRAS_RIG_H
#include "link.h"

#define RIG_WATCHDOG_US 100000ul      /* no SetDuties/Heartbeat/Arm for this long: cut */
#define RIG_IMU_TIMEOUT_US 100000ul   /* no complete IMU sample for longer: fault bit 3 */
#define RIG_DUTY_MAX 10000u           /* 100.00 % */
#define RIG_DUTY_IDLE 5000u           /* ESC zero throttle: arming needs every duty <= this */
#define RIG_DEFAULT_CEILING 7400u
#define RIG_DEFAULT_TELEMETRY_HZ 500u

/* Where frames go (a UART ring buffer on the AVR, a capture buffer in the tests). */
typedef void (*rig_tx_fn)(void *ctx, const uint8_t *frame, size_t len);

typedef struct {
    uint16_t duty_ceiling;   /* 0.01 % */
    uint16_t telemetry_hz;   /* 1..1000 */
} rig_config_t;

typedef struct {
    rig_config_t cfg;
    rig_tx_fn tx;
    void *tx_ctx;
    link_decoder_t dec;
    uint8_t armed;
    uint8_t streaming;       /* a Hello has arrived */
    uint8_t clamped;         /* armed and some commanded duty above the ceiling */
    uint8_t faults;
    uint8_t tx_seq;
    uint8_t last_rx_seq;     /* cmd_echo: seq of the last valid frame of a known type */
    uint16_t commanded[4];   /* last SetDuties, each min(wire, 10000); survives disarm */
    uint16_t output[4];      /* what the ESC outputs carry */
    uint32_t last_cmd_us;
    uint32_t last_imu_us;
    uint32_t next_telem_us;
    uint32_t telem_period_us;
    uint8_t imu_fresh;
    int16_t gyro[3], accel[3], mag[3];
    uint32_t watchdog_trips; /* for diagnostics */
} rig_t;

void rig_init(rig_t *r, const rig_config_t *cfg, rig_tx_fn tx, void *ctx, uint32_t now_us);
/* One byte from the PC link. */
void rig_rx_byte(rig_t *r, uint8_t b, uint32_t now_us);
/* A complete IMU sample (telemetry units, rig axes). */
void rig_imu_sample(rig_t *r, const int16_t gyro[3], const int16_t accel[3],
                    const int16_t mag[3], uint32_t now_us);
/* Run the watchdog and the IMU timeout, and send telemetry if due. Call often (every
 * main-loop pass); enc_* are the encoder counts now. */
void rig_poll(rig_t *r, uint32_t now_us, int32_t enc_pitch, int32_t enc_yaw);
/* The telemetry frame rig_poll would send now (for tests); does not change state. */
void rig_telemetry(const rig_t *r, uint32_t now_us, int32_t enc_pitch, int32_t enc_yaw,
                   link_telemetry_t *t);
uint8_t rig_status_bits(const rig_t *r);

#endif
