/* rig.c — MCU protocol and safety logic (see rig.h). Every rule here is one of
 * docs/link-protocol.md's and matches src/hardware/emulator.rs; tests/host_tests.c checks each.
 * Must not touch hardware, allocate, block, or trust any field of a received frame. */
#include "rig.h"
#include <string.h>

static void send(rig_t *r, const link_msg_t *m)
{
    uint8_t f[LINK_MAX_FRAME];
    size_t n = link_encode_frame(m, r->tx_seq, f);
    r->tx_seq++;
    if (n && r->tx)
        r->tx(r->tx_ctx, f, n);
}

uint8_t rig_status_bits(const rig_t *r)
{
    return (uint8_t)((r->armed ? ST_ARMED : 0) | (r->clamped ? ST_CLAMPED : 0));
}

/* Outputs from arming, commanded duties and the ceiling; called after every change. */
static void apply_outputs(rig_t *r)
{
    r->clamped = 0;
    for (int i = 0; i < 4; i++) {
        uint16_t d = 0;
        if (r->armed) {
            d = r->commanded[i];
            if (d > r->cfg.duty_ceiling) {
                d = r->cfg.duty_ceiling;
                r->clamped = 1;
            }
        }
        r->output[i] = d;
    }
}

void rig_init(rig_t *r, const rig_config_t *cfg, rig_tx_fn tx, void *ctx, uint32_t now_us)
{
    memset(r, 0, sizeof *r);
    r->cfg = *cfg;
    if (r->cfg.duty_ceiling > RIG_DUTY_MAX)
        r->cfg.duty_ceiling = RIG_DUTY_MAX;
    if (r->cfg.telemetry_hz == 0)
        r->cfg.telemetry_hz = 1;
    if (r->cfg.telemetry_hz > 1000)
        r->cfg.telemetry_hz = 1000;
    r->tx = tx;
    r->tx_ctx = ctx;
    link_decoder_init(&r->dec);
    r->telem_period_us = 1000000ul / r->cfg.telemetry_hz;
    r->next_telem_us = now_us + r->telem_period_us;
    r->last_cmd_us = now_us;
    r->last_imu_us = now_us;
    apply_outputs(r); /* disarmed: all zero */
}

static void send_status(rig_t *r, uint8_t echo_type)
{
    link_msg_t s;
    s.type = LINK_STATUS;
    s.u.status.status = rig_status_bits(r);
    s.u.status.faults = r->faults;
    s.u.status.echo_type = echo_type;
    send(r, &s);
}

static void handle(rig_t *r, const link_msg_t *m, uint32_t now_us)
{
    switch (m->type) {
    case LINK_HELLO: {
        /* Any version is answered with our own; the PC decides. A Hello mid-stream is
         * answered again and changes nothing else. */
        link_msg_t a;
        r->streaming = 1;
        a.type = LINK_HELLO_ACK;
        a.u.hello_ack.version = LINK_PROTOCOL_VERSION;
        a.u.hello_ack.duty_ceiling = r->cfg.duty_ceiling;
        a.u.hello_ack.telemetry_hz = r->cfg.telemetry_hz;
        send(r, &a);
        break;
    }
    case LINK_SET_DUTIES:
        r->last_cmd_us = now_us;
        for (int i = 0; i < 4; i++)
            r->commanded[i] = m->u.duties[i] > RIG_DUTY_MAX ? RIG_DUTY_MAX : m->u.duties[i];
        apply_outputs(r);
        break;
    case LINK_HEARTBEAT:
        r->last_cmd_us = now_us;
        break;
    case LINK_ARM: {
        uint8_t idle = 1;
        r->last_cmd_us = now_us; /* any Arm feeds the watchdog (as the emulator) */
        for (int i = 0; i < 4; i++)
            if (r->commanded[i] > RIG_DUTY_IDLE)
                idle = 0;
        if (m->u.magic == LINK_ARM_MAGIC && idle) {
            r->armed = 1;
            r->faults &= (uint8_t)~(FLT_WATCHDOG | FLT_ARM_REFUSED);
        } else {
            /* Refused: bit 2 set; an armed rig stays armed (the refusal changes nothing). */
            r->faults |= FLT_ARM_REFUSED;
        }
        apply_outputs(r);
        send_status(r, LINK_ARM);
        break;
    }
    case LINK_DISARM:
        r->armed = 0;
        apply_outputs(r);
        send_status(r, LINK_DISARM);
        break;
    default:
        /* MCU->PC types arriving here (a looped-back port) are valid frames and ignored. */
        break;
    }
}

void rig_rx_byte(rig_t *r, uint8_t b, uint32_t now_us)
{
    uint8_t seq;
    link_msg_t m;
    switch (link_decoder_push(&r->dec, b, &seq, &m)) {
    case LINK_MSG:
        r->last_rx_seq = seq;
        handle(r, &m, now_us);
        break;
    case LINK_CRC_ERROR:
    case LINK_MALFORMED:
        r->faults |= FLT_BAD_FRAME;
        break;
    case LINK_IGNORED: /* unknown type, good CRC: not an error, not echoed */
    case LINK_NONE:
        break;
    }
}

void rig_imu_sample(rig_t *r, const int16_t gyro[3], const int16_t accel[3],
                    const int16_t mag[3], uint32_t now_us)
{
    memcpy(r->gyro, gyro, sizeof r->gyro);
    memcpy(r->accel, accel, sizeof r->accel);
    memcpy(r->mag, mag, sizeof r->mag);
    r->imu_fresh = 1;
    r->last_imu_us = now_us;
    r->faults &= (uint8_t)~FLT_IMU_TIMEOUT;
}

void rig_telemetry(const rig_t *r, uint32_t now_us, int32_t enc_pitch, int32_t enc_yaw,
                   link_telemetry_t *t)
{
    t->mcu_time_us = now_us;
    t->enc_pitch = enc_pitch;
    t->enc_yaw = enc_yaw;
    memcpy(t->gyro, r->gyro, sizeof t->gyro);
    memcpy(t->accel, r->accel, sizeof t->accel);
    memcpy(t->mag, r->mag, sizeof t->mag);
    memcpy(t->duty_echo, r->output, sizeof t->duty_echo);
    t->status = (uint8_t)(rig_status_bits(r) | (r->imu_fresh ? ST_IMU_FRESH : 0));
    t->faults = r->faults;
    t->cmd_echo = r->last_rx_seq;
}

void rig_poll(rig_t *r, uint32_t now_us, int32_t enc_pitch, int32_t enc_yaw)
{
    /* Wrap-safe: differences of uint32 µs stay right across the 71-minute wrap. */
    if (r->armed && (uint32_t)(now_us - r->last_cmd_us) >= RIG_WATCHDOG_US) {
        r->armed = 0;
        r->faults |= FLT_WATCHDOG;
        r->watchdog_trips++;
        apply_outputs(r);
    }
    if ((uint32_t)(now_us - r->last_imu_us) > RIG_IMU_TIMEOUT_US) {
        r->faults |= FLT_IMU_TIMEOUT;
        r->last_imu_us = now_us - RIG_IMU_TIMEOUT_US - 1u; /* keep the difference from wrapping */
    }
    if ((int32_t)(now_us - r->next_telem_us) >= 0) {
        r->next_telem_us += r->telem_period_us;
        /* Far behind (a stall): restart the grid rather than burst. */
        if ((int32_t)(now_us - r->next_telem_us) >= 0)
            r->next_telem_us = now_us + r->telem_period_us;
        if (r->streaming) {
            link_msg_t m;
            m.type = LINK_TELEMETRY;
            rig_telemetry(r, now_us, enc_pitch, enc_yaw, &m.u.telemetry);
            r->imu_fresh = 0;
            r->faults &= (uint8_t)~FLT_BAD_FRAME;
            send(r, &m);
        }
    }
}
