/* link.c — link protocol v2 messages, frame encoder and decoder (see link.h). Must not
 * allocate, touch hardware, or read/write outside its buffers on any input: every byte
 * sequence is handled (counted and dropped) without harm. */
#include "link.h"
#include "cobs.h"
#include "crc16.h"
#include <string.h>

int link_payload_len(uint8_t type)
{
    switch (type) {
    case LINK_HELLO: return 1;
    case LINK_SET_DUTIES: return 8;
    case LINK_ARM: return 2;
    case LINK_DISARM: return 0;
    case LINK_HEARTBEAT: return 2;
    case LINK_HELLO_ACK: return 5;
    case LINK_TELEMETRY: return 41;
    case LINK_STATUS: return 3;
    default: return -1;
    }
}

static uint8_t *put16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); return p + 2; }
static uint8_t *put32(uint8_t *p, uint32_t v) { p = put16(p, (uint16_t)v); return put16(p, (uint16_t)(v >> 16)); }
static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static uint32_t get32(const uint8_t *p) { return get16(p) | ((uint32_t)get16(p + 2) << 16); }

size_t link_encode_frame(const link_msg_t *m, uint8_t seq, uint8_t out[LINK_MAX_FRAME])
{
    uint8_t body[LINK_MAX_BODY];
    uint8_t *p = body + 2;
    int plen = link_payload_len(m->type);
    if (plen < 0)
        return 0;
    body[0] = m->type;
    body[1] = seq;
    switch (m->type) {
    case LINK_HELLO: *p++ = m->u.version; break;
    case LINK_SET_DUTIES: for (int i = 0; i < 4; i++) p = put16(p, m->u.duties[i]); break;
    case LINK_ARM: p = put16(p, m->u.magic); break;
    case LINK_DISARM: break;
    case LINK_HEARTBEAT: p = put16(p, m->u.pc_time_ms); break;
    case LINK_HELLO_ACK:
        *p++ = m->u.hello_ack.version;
        p = put16(p, m->u.hello_ack.duty_ceiling);
        p = put16(p, m->u.hello_ack.telemetry_hz);
        break;
    case LINK_TELEMETRY: {
        const link_telemetry_t *t = &m->u.telemetry;
        p = put32(p, t->mcu_time_us);
        p = put32(p, (uint32_t)t->enc_pitch);
        p = put32(p, (uint32_t)t->enc_yaw);
        for (int i = 0; i < 3; i++) p = put16(p, (uint16_t)t->gyro[i]);
        for (int i = 0; i < 3; i++) p = put16(p, (uint16_t)t->accel[i]);
        for (int i = 0; i < 3; i++) p = put16(p, (uint16_t)t->mag[i]);
        for (int i = 0; i < 4; i++) p = put16(p, t->duty_echo[i]);
        *p++ = t->status;
        *p++ = t->faults;
        *p++ = t->cmd_echo;
        break;
    }
    case LINK_STATUS:
        *p++ = m->u.status.status;
        *p++ = m->u.status.faults;
        *p++ = m->u.status.echo_type;
        break;
    }
    size_t n = 2u + (size_t)plen;
    uint16_t crc = crc16(body, n);
    body[n++] = (uint8_t)crc;
    body[n++] = (uint8_t)(crc >> 8);
    int k = cobs_encode(body, n, out, LINK_MAX_FRAME - 1);
    if (k < 0)
        return 0;
    out[k] = 0;
    return (size_t)k + 1;
}

int link_parse_body(const uint8_t *b, size_t n, uint8_t *seq, link_msg_t *m)
{
    if (n < 4)
        return 0;
    int plen = link_payload_len(b[0]);
    if (plen < 0 || n != (size_t)plen + 4u)
        return 0;
    const uint8_t *p = b + 2;
    memset(m, 0, sizeof *m);
    m->type = b[0];
    *seq = b[1];
    switch (m->type) {
    case LINK_HELLO: m->u.version = p[0]; break;
    case LINK_SET_DUTIES: for (int i = 0; i < 4; i++) m->u.duties[i] = get16(p + 2 * i); break;
    case LINK_ARM: m->u.magic = get16(p); break;
    case LINK_DISARM: break;
    case LINK_HEARTBEAT: m->u.pc_time_ms = get16(p); break;
    case LINK_HELLO_ACK:
        m->u.hello_ack.version = p[0];
        m->u.hello_ack.duty_ceiling = get16(p + 1);
        m->u.hello_ack.telemetry_hz = get16(p + 3);
        break;
    case LINK_TELEMETRY: {
        link_telemetry_t *t = &m->u.telemetry;
        t->mcu_time_us = get32(p);
        t->enc_pitch = (int32_t)get32(p + 4);
        t->enc_yaw = (int32_t)get32(p + 8);
        for (int i = 0; i < 3; i++) t->gyro[i] = (int16_t)get16(p + 12 + 2 * i);
        for (int i = 0; i < 3; i++) t->accel[i] = (int16_t)get16(p + 18 + 2 * i);
        for (int i = 0; i < 3; i++) t->mag[i] = (int16_t)get16(p + 24 + 2 * i);
        for (int i = 0; i < 4; i++) t->duty_echo[i] = get16(p + 30 + 2 * i);
        t->status = p[38];
        t->faults = p[39];
        t->cmd_echo = p[40];
        break;
    }
    case LINK_STATUS:
        m->u.status.status = p[0];
        m->u.status.faults = p[1];
        m->u.status.echo_type = p[2];
        break;
    }
    return 1;
}

void link_decoder_init(link_decoder_t *d)
{
    memset(d, 0, sizeof *d);
}

static void track_seq(link_decoder_t *d, uint8_t seq)
{
    if (d->have_seq) {
        uint8_t gap = (uint8_t)(seq - d->last_seq - 1u);
        if (gap != 255u) /* 255: a repeated frame, not 255 lost ones */
            d->stats.dropped += gap;
    }
    d->have_seq = 1;
    d->last_seq = seq;
}

static enum link_outcome decode_current(link_decoder_t *d, uint8_t *seq, link_msg_t *m)
{
    uint8_t body[LINK_MAX_BODY];
    int n = cobs_decode(d->buf, d->len, body, sizeof body);
    if (n < 4) {
        d->stats.malformed++;
        return LINK_MALFORMED;
    }
    uint16_t crc = (uint16_t)(body[n - 2] | ((uint16_t)body[n - 1] << 8));
    if (crc16(body, (size_t)n - 2u) != crc) {
        d->stats.crc_errors++;
        return LINK_CRC_ERROR;
    }
    if (link_payload_len(body[0]) < 0) {
        /* Unknown type, good CRC: a newer peer's message. Ignored; its seq still counts. */
        track_seq(d, body[1]);
        d->stats.ignored++;
        return LINK_IGNORED;
    }
    if (!link_parse_body(body, (size_t)n, seq, m)) {
        d->stats.malformed++;
        return LINK_MALFORMED;
    }
    track_seq(d, *seq);
    d->stats.frames_ok++;
    return LINK_MSG;
}

enum link_outcome link_decoder_push(link_decoder_t *d, uint8_t b, uint8_t *seq, link_msg_t *m)
{
    enum link_outcome r = LINK_NONE;
    if (b != 0) {
        if (d->len < sizeof d->buf)
            d->buf[d->len++] = b;
        else
            d->overflow = 1; /* keep dropping until the next delimiter */
        return LINK_NONE;
    }
    if (d->overflow) {
        d->stats.malformed++;
        r = LINK_MALFORMED;
    } else if (d->len > 0) {
        r = decode_current(d, seq, m);
    }
    d->len = 0;
    d->overflow = 0;
    return r;
}
