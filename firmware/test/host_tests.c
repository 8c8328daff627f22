/* host_tests.c — unit tests of the portable firmware code (COBS, CRC, frames, decoder, the
 * MCU safety logic in rig.c, the UM7 parser, quadrature), built with the host gcc by
 * `make -C firmware test`. Reads ../tests/data/link_frames.txt (the contract shared with the
 * Rust codec). Exits non-zero on any failure. Must not depend on AVR headers. */
#include "../src/cobs.h"
#include "../src/crc16.h"
#include "../src/link.h"
#include "../src/quad.h"
#include "../src/rig.h"
#include "../src/um7.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures, checks;
#define CHECK(c) do { checks++; if (!(c)) { failures++; fprintf(stderr, "%s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #c); } } while (0)
#define CHECK_EQ(a, b) do { long long _a = (long long)(a), _b = (long long)(b); checks++; if (_a != _b) { failures++; fprintf(stderr, "%s:%d: %s == %lld, expected %s == %lld\n", __FILE__, __LINE__, #a, _a, #b, _b); } } while (0)

/* ---- helpers ---- */
static int hex2bin(const char *h, uint8_t *out, int cap)
{
    int n = 0;
    size_t L = strlen(h);
    if (L % 2)
        return -1;
    for (size_t i = 0; i < L; i += 2) {
        unsigned v;
        if (n >= cap || sscanf(h + i, "%2x", &v) != 1)
            return -1;
        out[n++] = (uint8_t)v;
    }
    return n;
}

/* Frames captured from the rig. */
typedef struct { uint8_t seq; link_msg_t msg; } cap_t;
static cap_t caps[256];
static int ncaps;
static void capture(void *ctx, const uint8_t *f, size_t n)
{
    link_decoder_t *d = ctx;
    for (size_t i = 0; i < n; i++) {
        uint8_t s; link_msg_t m;
        if (link_decoder_push(d, f[i], &s, &m) == LINK_MSG && ncaps < 256) {
            caps[ncaps].seq = s;
            caps[ncaps].msg = m;
            ncaps++;
        }
    }
}
static link_decoder_t pc_rx;  /* decodes what the rig sends */

static void send_to(rig_t *r, const link_msg_t *m, uint8_t seq, uint32_t t)
{
    uint8_t f[LINK_MAX_FRAME];
    size_t n = link_encode_frame(m, seq, f);
    for (size_t i = 0; i < n; i++)
        rig_rx_byte(r, f[i], t);
}
static link_msg_t mk_duties(uint16_t a, uint16_t b, uint16_t c, uint16_t d)
{
    link_msg_t m; memset(&m, 0, sizeof m);
    m.type = LINK_SET_DUTIES;
    m.u.duties[0] = a; m.u.duties[1] = b; m.u.duties[2] = c; m.u.duties[3] = d;
    return m;
}
static link_msg_t mk(uint8_t type, uint16_t v)
{
    link_msg_t m; memset(&m, 0, sizeof m);
    m.type = type;
    if (type == LINK_ARM) m.u.magic = v;
    if (type == LINK_HELLO) m.u.version = (uint8_t)v;
    if (type == LINK_HEARTBEAT) m.u.pc_time_ms = v;
    return m;
}
static const cap_t *last_of(uint8_t type)
{
    for (int i = ncaps - 1; i >= 0; i--)
        if (caps[i].msg.type == type)
            return &caps[i];
    return NULL;
}
static int count_of(uint8_t type)
{
    int n = 0;
    for (int i = 0; i < ncaps; i++)
        n += caps[i].msg.type == type;
    return n;
}
static rig_t R;
static uint8_t pc_seq;
static void fresh_rig(uint32_t t0)
{
    rig_config_t c = {RIG_DEFAULT_CEILING, RIG_DEFAULT_TELEMETRY_HZ};
    ncaps = 0;
    pc_seq = 0;
    link_decoder_init(&pc_rx);
    rig_init(&R, &c, capture, &pc_rx, t0);
}
static void pc(const link_msg_t m, uint32_t t) { send_to(&R, &m, pc_seq++, t); }
/* Run the rig's loop from t0 to t1 in 100 µs steps. */
static void run(uint32_t t0, uint32_t t1)
{
    for (uint32_t t = t0; (int32_t)(t1 - t) >= 0; t += 100)
        rig_poll(&R, t, 0, 0);
}

/* ---- tests ---- */
static void test_crc_and_cobs(void)
{
    CHECK_EQ(crc16((const uint8_t *)"123456789", 9), 0x29B1);
    uint8_t out[16], back[16];
    const uint8_t v1[] = {0x11, 0x22, 0x00, 0x33};
    int n = cobs_encode(v1, 4, out, sizeof out);
    CHECK_EQ(n, 5);
    CHECK(memcmp(out, "\x03\x11\x22\x02\x33", 5) == 0);
    const uint8_t z[] = {0};
    n = cobs_encode(z, 1, out, sizeof out);
    CHECK(n == 2 && out[0] == 1 && out[1] == 1);
    /* Round trips of pseudo-random data, up to 600 bytes (blocks of 254 included). */
    static uint8_t src[600], enc[610], dec[601];
    uint32_t x = 12345;
    for (int len = 0; len <= 600; len += 7) {
        for (int i = 0; i < len; i++) { x = x * 1103515245u + 12345u; src[i] = (uint8_t)((x >> 16) % 3 == 0 ? 0 : x >> 24); }
        int e = cobs_encode(src, (size_t)len, enc, sizeof enc);
        CHECK(e > 0);
        int ok = 1;
        for (int i = 0; i < e; i++) if (enc[i] == 0) ok = 0;
        CHECK(ok);
        int d = cobs_decode(enc, (size_t)e, dec, sizeof dec);
        CHECK_EQ(d, len);
        CHECK(memcmp(dec, src, (size_t)len) == 0);
    }
    CHECK_EQ(cobs_encode(v1, 4, out, 4), -1); /* too small */
    CHECK_EQ(cobs_decode(out, 5, back, 3), -1);
}

static void fields_to_msg(const char *name, const char *fields, link_msg_t *m)
{
    long long v[32] = {0};
    int n = 0;
    if (strcmp(fields, "-") != 0) {
        const char *p = fields;
        while (*p && n < 32) {
            v[n++] = strtoll(p, (char **)&p, 10);
            if (*p == ',') p++;
        }
    }
    memset(m, 0, sizeof *m);
    if (!strcmp(name, "Hello")) { m->type = LINK_HELLO; m->u.version = (uint8_t)v[0]; }
    else if (!strcmp(name, "SetDuties")) { m->type = LINK_SET_DUTIES; for (int i = 0; i < 4; i++) m->u.duties[i] = (uint16_t)v[i]; }
    else if (!strcmp(name, "Arm")) { m->type = LINK_ARM; m->u.magic = (uint16_t)v[0]; }
    else if (!strcmp(name, "Disarm")) { m->type = LINK_DISARM; }
    else if (!strcmp(name, "Heartbeat")) { m->type = LINK_HEARTBEAT; m->u.pc_time_ms = (uint16_t)v[0]; }
    else if (!strcmp(name, "HelloAck")) { m->type = LINK_HELLO_ACK; m->u.hello_ack.version = (uint8_t)v[0]; m->u.hello_ack.duty_ceiling = (uint16_t)v[1]; m->u.hello_ack.telemetry_hz = (uint16_t)v[2]; }
    else if (!strcmp(name, "Status")) { m->type = LINK_STATUS; m->u.status.status = (uint8_t)v[0]; m->u.status.faults = (uint8_t)v[1]; m->u.status.echo_type = (uint8_t)v[2]; }
    else if (!strcmp(name, "Telemetry")) {
        link_telemetry_t *t = &m->u.telemetry;
        m->type = LINK_TELEMETRY;
        t->mcu_time_us = (uint32_t)v[0]; t->enc_pitch = (int32_t)v[1]; t->enc_yaw = (int32_t)v[2];
        for (int i = 0; i < 3; i++) { t->gyro[i] = (int16_t)v[3 + i]; t->accel[i] = (int16_t)v[6 + i]; t->mag[i] = (int16_t)v[9 + i]; }
        for (int i = 0; i < 4; i++) t->duty_echo[i] = (uint16_t)v[12 + i];
        t->status = (uint8_t)v[16]; t->faults = (uint8_t)v[17]; t->cmd_echo = (uint8_t)v[18];
    } else {
        m->type = 0xEE;
    }
}

static int msg_eq(const link_msg_t *a, const link_msg_t *b)
{
    /* Compare through the wire form: padding bytes of the union do not matter. */
    uint8_t fa[LINK_MAX_FRAME], fb[LINK_MAX_FRAME];
    size_t na = link_encode_frame(a, 0, fa), nb = link_encode_frame(b, 0, fb);
    return a->type == b->type && na == nb && memcmp(fa, fb, na) == 0;
}

static void test_contract_file(const char *path)
{
    FILE *f = fopen(path, "r");
    CHECK(f != NULL);
    if (!f) { fprintf(stderr, "cannot open %s\n", path); return; }
    char line[1024];
    int n_ok = 0, n_bad = 0;
    while (fgets(line, sizeof line, f)) {
        char kind[16], a[32], b[256], c[512], d[512], e[512];
        if (line[0] == '#' || line[0] == '\n')
            continue;
        if (sscanf(line, "%15s", kind) != 1)
            continue;
        if (!strcmp(kind, "ok")) {
            unsigned seq;
            CHECK(sscanf(line, "ok %31s %u %255s %511s %511s", a, &seq, b, d, e) == 5);
            link_msg_t m, got;
            fields_to_msg(a, b, &m);
            uint8_t frame[LINK_MAX_FRAME], want[600], body[600], dec[LINK_MAX_BODY];
            int nw = hex2bin(e, want, sizeof want), nb = hex2bin(d, body, sizeof body);
            size_t nf = link_encode_frame(&m, (uint8_t)seq, frame);
            CHECK_EQ(nf, nw);
            int same = nf == (size_t)nw && memcmp(frame, want, nf) == 0;
            if (!same) fprintf(stderr, "  encode mismatch for %s", line);
            CHECK(same);
            /* Body: the COBS decode of the frame without its delimiter. */
            int nd = cobs_decode(want, (size_t)nw - 1, dec, sizeof dec);
            CHECK(nd == nb && memcmp(dec, body, (size_t)nb) == 0);
            link_decoder_t dd; link_decoder_init(&dd);
            int msgs = 0; uint8_t s = 0;
            for (int i = 0; i < nw; i++)
                if (link_decoder_push(&dd, want[i], &s, &got) == LINK_MSG) msgs++;
            CHECK_EQ(msgs, 1);
            CHECK_EQ(s, seq);
            CHECK(msg_eq(&got, &m));
            CHECK_EQ(dd.stats.frames_ok, 1);
            n_ok++;
        } else if (!strcmp(kind, "bad")) {
            CHECK(sscanf(line, "bad %31s %511s", a, c) == 2);
            uint8_t raw[300];
            int nr = hex2bin(c, raw, sizeof raw);
            CHECK(nr > 0);
            link_decoder_t dd; link_decoder_init(&dd);
            int msgs = 0; uint8_t s; link_msg_t got;
            for (int i = 0; i < nr; i++)
                if (link_decoder_push(&dd, raw[i], &s, &got) == LINK_MSG) msgs++;
            CHECK_EQ(msgs, 0);
            link_stats_t st = dd.stats;
            int crc = !strcmp(a, "crc"), mal = !strcmp(a, "malformed"), ign = !strcmp(a, "ignored"), emp = !strcmp(a, "empty");
            CHECK(crc || mal || ign || emp);
            int okk = st.crc_errors == (uint32_t)crc && st.malformed == (uint32_t)mal && st.ignored == (uint32_t)ign && st.frames_ok == 0;
            if (!okk) fprintf(stderr, "  outcome mismatch (crc %u mal %u ign %u) for %s", (unsigned)st.crc_errors, (unsigned)st.malformed, (unsigned)st.ignored, line);
            CHECK(okk);
            n_bad++;
        } else {
            fprintf(stderr, "unknown line: %s", line);
            CHECK(0);
        }
    }
    fclose(f);
    printf("contract file: %d valid frames, %d invalid frames checked\n", n_ok, n_bad);
    CHECK(n_ok >= 15 && n_bad >= 10);
}

static void test_decoder_stream(void)
{
    /* Junk, then 20 frames; then a gap; then garbage of every byte value: never a crash, all
     * frames found, gaps counted. */
    link_decoder_t d; link_decoder_init(&d);
    uint8_t s; link_msg_t m;
    const char *junk = "\x13\x37junk junk";
    for (const char *p = junk; *p; p++) link_decoder_push(&d, (uint8_t)*p, &s, &m);
    link_decoder_push(&d, 0, &s, &m);
    int got = 0;
    for (int i = 0; i < 20; i++) {
        if (i == 5 || i == 6) continue; /* lost */
        link_msg_t h = mk(LINK_HEARTBEAT, (uint16_t)i);
        uint8_t f[LINK_MAX_FRAME];
        size_t n = link_encode_frame(&h, (uint8_t)i, f);
        for (size_t k = 0; k < n; k++)
            if (link_decoder_push(&d, f[k], &s, &m) == LINK_MSG) { got++; CHECK_EQ(m.u.pc_time_ms, i); }
    }
    CHECK_EQ(got, 18);
    CHECK_EQ(d.stats.dropped, 2);
    CHECK_EQ(d.stats.malformed, 1); /* the junk */
    uint32_t x = 1;
    for (long i = 0; i < 2000000; i++) {
        x = x * 1664525u + 1013904223u;
        link_decoder_push(&d, (uint8_t)(x >> 24), &s, &m);
        CHECK(d.len <= sizeof d.buf);
    }
}

static void test_handshake_and_streaming(void)
{
    fresh_rig(1000);
    for (int i = 0; i < 4; i++) CHECK_EQ(R.output[i], 0);
    run(1000, 50000);
    CHECK_EQ(ncaps, 0); /* nothing before the first Hello */
    pc(mk(LINK_HELLO, 2), 50000);
    const cap_t *a = last_of(LINK_HELLO_ACK);
    CHECK(a != NULL);
    if (a) {
        CHECK_EQ(a->msg.u.hello_ack.version, 2);
        CHECK_EQ(a->msg.u.hello_ack.duty_ceiling, 7400);
        CHECK_EQ(a->msg.u.hello_ack.telemetry_hz, 500);
    }
    ncaps = 0;
    run(50000, 150000);
    /* 100 ms at 500 Hz: 50 telemetry frames (±1 at the edges). */
    int nt = count_of(LINK_TELEMETRY);
    CHECK(nt >= 49 && nt <= 51);
    CHECK_EQ(caps[1].seq, (uint8_t)(caps[0].seq + 1));
    /* A version mismatch is answered with our version, and telemetry keeps streaming. */
    ncaps = 0;
    pc(mk(LINK_HELLO, 1), 150000);
    CHECK(last_of(LINK_HELLO_ACK) && last_of(LINK_HELLO_ACK)->msg.u.hello_ack.version == 2);
    run(150000, 160000);
    CHECK(count_of(LINK_TELEMETRY) >= 4);
    CHECK_EQ(R.armed, 0); /* the watchdog never trips a disarmed rig, even without commands */
    CHECK_EQ(R.faults & FLT_WATCHDOG, 0);
}

static void test_arming(void)
{
    fresh_rig(0);
    pc(mk(LINK_HELLO, 2), 0);
    /* Wrong magic: refused, bit 2, Status answers. */
    pc(mk(LINK_ARM, 0x1234), 1000);
    CHECK_EQ(R.armed, 0);
    CHECK(R.faults & FLT_ARM_REFUSED);
    const cap_t *s = last_of(LINK_STATUS);
    CHECK(s && s->msg.u.status.echo_type == LINK_ARM && (s->msg.u.status.faults & FLT_ARM_REFUSED) && !(s->msg.u.status.status & ST_ARMED));
    /* A commanded duty above zero throttle: refused. */
    pc(mk_duties(5001, 0, 0, 0), 2000);
    pc(mk(LINK_ARM, LINK_ARM_MAGIC), 3000);
    CHECK_EQ(R.armed, 0);
    /* Accepted but not applied while disarmed. */
    CHECK_EQ(R.output[0], 0);
    pc(mk_duties(5000, 5000, 5000, 0), 4000);
    pc(mk(LINK_ARM, LINK_ARM_MAGIC), 5000);
    CHECK_EQ(R.armed, 1);
    CHECK_EQ(R.faults & FLT_ARM_REFUSED, 0); /* a successful Arm clears bit 2 */
    s = last_of(LINK_STATUS);
    CHECK(s && (s->msg.u.status.status & ST_ARMED) && s->msg.u.status.faults == 0);
    CHECK_EQ(R.output[0], 5000);
    /* Ceiling: 8000 -> 7400 with status bit 2; 12000 -> 10000 -> 7400. */
    pc(mk_duties(8000, 12000, 7400, 100), 6000);
    CHECK_EQ(R.output[0], 7400);
    CHECK_EQ(R.output[1], 7400);
    CHECK_EQ(R.output[2], 7400);
    CHECK_EQ(R.output[3], 100);
    CHECK_EQ(R.commanded[1], 10000);
    CHECK(rig_status_bits(&R) & ST_CLAMPED);
    pc(mk_duties(7400, 0, 0, 0), 7000);
    CHECK_EQ(rig_status_bits(&R) & ST_CLAMPED, 0);
    /* Wrong magic while armed: refused (bit 2) and still armed. */
    pc(mk(LINK_ARM, 0), 8000);
    CHECK_EQ(R.armed, 1);
    CHECK(R.faults & FLT_ARM_REFUSED);
    /* Right magic while armed with a duty above idle: refused too, still armed. */
    pc(mk(LINK_ARM, LINK_ARM_MAGIC), 9000);
    CHECK_EQ(R.armed, 1);
    CHECK(R.faults & FLT_ARM_REFUSED);
    /* Telemetry echoes the outputs. */
    ncaps = 0;
    run(9000, 12000);
    const cap_t *t = last_of(LINK_TELEMETRY);
    CHECK(t && t->msg.u.telemetry.duty_echo[0] == 7400 && (t->msg.u.telemetry.status & ST_ARMED) && t->msg.u.telemetry.cmd_echo == (uint8_t)(pc_seq - 1));
    /* Disarm: outputs zero at once, Status answers; the commanded duties stay. */
    pc(mk(LINK_DISARM, 0), 12500);
    CHECK_EQ(R.armed, 0);
    for (int i = 0; i < 4; i++) CHECK_EQ(R.output[i], 0);
    s = last_of(LINK_STATUS);
    CHECK(s && s->msg.u.status.echo_type == LINK_DISARM && !(s->msg.u.status.status & ST_ARMED));
    CHECK_EQ(R.commanded[0], 7400);
    CHECK_EQ(rig_status_bits(&R) & ST_CLAMPED, 0);
}

static void test_watchdog(uint32_t t0)
{
    fresh_rig(t0);
    pc(mk(LINK_HELLO, 2), t0);
    pc(mk_duties(5000, 0, 0, 0), t0 + 1000);
    pc(mk(LINK_ARM, LINK_ARM_MAGIC), t0 + 2000);
    CHECK_EQ(R.armed, 1);
    pc(mk_duties(6000, 0, 0, 0), t0 + 10000);
    /* Heartbeats keep it alive for a second. */
    for (uint32_t dt = 10000; dt < 1010000; dt += 100) {
        if (dt % 50000 == 0) pc(mk(LINK_HEARTBEAT, 0), t0 + dt);
        rig_poll(&R, t0 + dt, 0, 0);
    }
    CHECK_EQ(R.armed, 1);
    uint32_t last = t0 + 1000000; /* the last heartbeat */
    rig_poll(&R, last + 99900, 0, 0);
    CHECK_EQ(R.armed, 1);
    CHECK_EQ(R.output[0], 6000);
    rig_poll(&R, last + 100000, 0, 0);
    CHECK_EQ(R.armed, 0);
    for (int i = 0; i < 4; i++) CHECK_EQ(R.output[i], 0);
    CHECK(R.faults & FLT_WATCHDOG);
    CHECK_EQ(R.watchdog_trips, 1);
    /* The commanded duties survive the trip, so re-arming needs an idle command first. */
    CHECK_EQ(R.commanded[0], 6000);
    pc(mk(LINK_ARM, LINK_ARM_MAGIC), last + 200000);
    CHECK_EQ(R.armed, 0);
    CHECK(R.faults & FLT_WATCHDOG); /* a refused Arm does not clear bit 0 */
    pc(mk_duties(0, 0, 0, 0), last + 210000);
    pc(mk(LINK_ARM, LINK_ARM_MAGIC), last + 220000);
    CHECK_EQ(R.armed, 1);
    CHECK_EQ(R.faults & FLT_WATCHDOG, 0); /* only a successful Arm clears it */
    /* Any Arm feeds it, a refused one too (wrong magic while armed: still armed). */
    pc(mk_duties(5000, 0, 0, 0), last + 230000);
    pc(mk(LINK_ARM, 0x0BAD), last + 320000);
    CHECK_EQ(R.armed, 1);
    rig_poll(&R, last + 410000, 0, 0); /* 180 ms after the SetDuties, 90 ms after the Arm */
    CHECK_EQ(R.armed, 1);
    rig_poll(&R, last + 420000, 0, 0);
    CHECK_EQ(R.armed, 0);
    CHECK(R.faults & FLT_WATCHDOG);
    pc(mk(LINK_ARM, LINK_ARM_MAGIC), last + 230000 + 200000);
    last += 200000;
    CHECK_EQ(R.armed, 1);
    /* SetDuties alone also feeds it; an unknown frame or a bad frame does not. */
    pc(mk_duties(5000, 0, 0, 0), last + 250000);
    rig_poll(&R, last + 349000, 0, 0);
    CHECK_EQ(R.armed, 1);
    const uint8_t unknown[] = {0x08, 0x42, 0x03, 0x09, 0x08, 0x07, 0xe4, 0xb8, 0x00};
    for (size_t i = 0; i < sizeof unknown; i++) rig_rx_byte(&R, unknown[i], last + 349500);
    rig_poll(&R, last + 350000, 0, 0);
    CHECK_EQ(R.armed, 0);
}

static void test_fault_bits_and_echo(void)
{
    fresh_rig(0);
    pc(mk(LINK_HELLO, 2), 0);
    run(0, 3000);
    uint8_t echo_before = R.last_rx_seq;
    /* Bad frame (CRC) -> bit 1 in the next telemetry only. */
    const uint8_t badcrc[] = {0x07, 0x02, 0x01, 0x88, 0x13, 0x88, 0x13, 0x01, 0x01, 0x01, 0x03, 0xd8, 0x14, 0x00};
    for (size_t i = 0; i < sizeof badcrc; i++) rig_rx_byte(&R, badcrc[i], 3100);
    CHECK(R.faults & FLT_BAD_FRAME);
    ncaps = 0;
    run(3100, 5100);
    CHECK(count_of(LINK_TELEMETRY) >= 1 && (caps[0].msg.u.telemetry.faults & FLT_BAD_FRAME));
    CHECK_EQ(R.faults & FLT_BAD_FRAME, 0);
    ncaps = 0;
    run(5100, 7100);
    CHECK(count_of(LINK_TELEMETRY) >= 1 && !(caps[0].msg.u.telemetry.faults & FLT_BAD_FRAME));
    /* An unknown type with a good CRC: no bit 1, cmd_echo unchanged. */
    uint8_t body[7] = {0x42, 0x33, 9, 8, 7, 0, 0}, enc[16];
    uint16_t c = crc16(body, 5);
    body[5] = (uint8_t)c; body[6] = (uint8_t)(c >> 8);
    int n = cobs_encode(body, 7, enc, sizeof enc);
    for (int i = 0; i < n; i++) rig_rx_byte(&R, enc[i], 7200);
    rig_rx_byte(&R, 0, 7200);
    CHECK_EQ(R.faults & FLT_BAD_FRAME, 0);
    CHECK_EQ(R.last_rx_seq, echo_before);
    /* A malformed frame (overflow) sets bit 1. */
    for (int i = 0; i < 100; i++) rig_rx_byte(&R, 0x55, 7300);
    rig_rx_byte(&R, 0, 7300);
    CHECK(R.faults & FLT_BAD_FRAME);
    /* An empty frame does not. */
    run(7300, 9300);
    CHECK_EQ(R.faults & FLT_BAD_FRAME, 0);
    rig_rx_byte(&R, 0, 9400);
    rig_rx_byte(&R, 0, 9400);
    CHECK_EQ(R.faults & FLT_BAD_FRAME, 0);
    /* cmd_echo follows every valid known frame, MCU->PC types included. */
    link_msg_t st; memset(&st, 0, sizeof st); st.type = LINK_STATUS;
    send_to(&R, &st, 0x77, 9500);
    CHECK_EQ(R.last_rx_seq, 0x77);
    /* IMU: fresh once per sample, timeout after 100 ms, cleared by a sample. */
    fresh_rig(0);
    pc(mk(LINK_HELLO, 2), 0);
    int16_t g[3] = {1, 2, 3}, a[3] = {0, 0, 981}, m[3] = {5, 6, 7};
    run(0, 100000);
    CHECK_EQ(R.faults & FLT_IMU_TIMEOUT, 0);
    run(100000, 100200);
    CHECK(R.faults & FLT_IMU_TIMEOUT); /* no IMU since power-up */
    rig_imu_sample(&R, g, a, m, 100300);
    CHECK_EQ(R.faults & FLT_IMU_TIMEOUT, 0);
    ncaps = 0;
    run(100300, 104300);
    CHECK(count_of(LINK_TELEMETRY) >= 2);
    CHECK(caps[0].msg.u.telemetry.status & ST_IMU_FRESH);
    CHECK_EQ(caps[0].msg.u.telemetry.accel[2], 981);
    CHECK_EQ(caps[1].msg.u.telemetry.status & ST_IMU_FRESH, 0);
    CHECK_EQ(caps[1].msg.u.telemetry.gyro[2], 3); /* the last sample stays */
    run(104300, 200500);
    CHECK(R.faults & FLT_IMU_TIMEOUT);
    /* Hello mid-stream: answered, nothing else changes. */
    pc(mk_duties(0, 0, 0, 0), 200600);
    pc(mk(LINK_ARM, LINK_ARM_MAGIC), 200700);
    CHECK_EQ(R.armed, 1);
    ncaps = 0;
    pc(mk(LINK_HELLO, 2), 200800);
    CHECK_EQ(count_of(LINK_HELLO_ACK), 1);
    CHECK_EQ(R.armed, 1);
}

static void test_um7(void)
{
    um7_t u; um7_init(&u);
    um7_sample_t s;
    uint8_t pk[80], data[16];
    int got = 0;
    const float accel[3] = {0.1f, 0.2f, -9.81f}, mag[3] = {0.5f, 0.0f, 0.8f}, gyro[3] = {1.0f, 2.0f, 3.0f};
    const float *vals[3] = {accel, mag, gyro};
    const uint8_t addrs[3] = {0x65, 0x69, 0x61};
    /* junk first, then a broadcast with a corrupted packet in the middle of a second one */
    const char *junk = "xx\0snq";
    for (int i = 0; i < 6; i++) um7_push(&u, (uint8_t)junk[i], &s);
    for (int rep = 0; rep < 2; rep++)
        for (int k = 0; k < 3; k++) {
            for (int i = 0; i < 3; i++) {
                uint32_t w; memcpy(&w, &vals[k][i], 4);
                data[4 * i] = (uint8_t)(w >> 24); data[4 * i + 1] = (uint8_t)(w >> 16);
                data[4 * i + 2] = (uint8_t)(w >> 8); data[4 * i + 3] = (uint8_t)w;
            }
            int n = um7_build_packet(pk, 0x80 | 0x40 | (3 << 2), addrs[k], data, 12);
            if (rep == 1 && k == 1) pk[n - 1] ^= 0xFF; /* bad checksum: this sample is lost */
            for (int i = 0; i < n; i++)
                if (um7_push(&u, pk[i], &s)) {
                    got++;
                    CHECK_EQ(s.gyro[0], 16); CHECK_EQ(s.gyro[1], -32); CHECK_EQ(s.gyro[2], -48);
                    CHECK_EQ(s.accel[2], 981); /* z up reads +g at rest */
                    CHECK_EQ(s.accel[1], -20);
                    CHECK_EQ(s.mag[0], 240); /* 0.5 x 48 uT = 24.0 uT */
                    CHECK_EQ(s.mag[2], -384);
                }
        }
    CHECK_EQ(got, 1);
    CHECK_EQ(u.rejected_packets, 1);
    CHECK_EQ(u.valid_packets, 5);
    /* Random bytes: never out of bounds. */
    uint32_t x = 7;
    for (long i = 0; i < 500000; i++) { x = x * 1664525u + 1013904223u; um7_push(&u, (uint8_t)(x >> 24), &s); CHECK(u.len <= UM7_MAX_PACKET); }
}

static void test_quad(void)
{
    quad_t q; quad_init(&q, 0, 0);
    const uint8_t fwd[4][2] = {{1, 0}, {1, 1}, {0, 1}, {0, 0}};
    for (int i = 0; i < 40; i++) quad_update(&q, fwd[i % 4][0], fwd[i % 4][1]);
    CHECK_EQ(q.count, 40);
    for (int i = 39; i >= 0; i--) { int j = (i + 3) % 4; quad_update(&q, fwd[j][0], fwd[j][1]); }
    CHECK_EQ(q.count, 0);
    CHECK_EQ(q.errors, 0);
    quad_update(&q, 1, 1); /* both changed: an error, no count */
    CHECK_EQ(q.count, 0);
    CHECK_EQ(q.errors, 1);
}

int main(int argc, char **argv)
{
    const char *frames = argc > 1 ? argv[1] : "../tests/data/link_frames.txt";
    test_crc_and_cobs();
    test_contract_file(frames);
    test_decoder_stream();
    test_handshake_and_streaming();
    test_arming();
    test_watchdog(5000);
    test_watchdog(0xFFFFFFFFu - 500000u); /* across the 71-minute wrap of the µs clock */
    test_fault_bits_and_echo();
    test_um7();
    test_quad();
    printf("%d checks, %d failures\n", checks, failures);
    return failures ? 1 : 0;
}
