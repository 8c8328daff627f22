/* um7.c — UM7 packet parser and sample assembler (see um7.h). Resynchronises as the Rust
 * decoder does: on a checksum mismatch it drops only the 's' and searches again. Must not
 * allocate, touch hardware, or index outside its buffer on any byte sequence. */
#include "um7.h"
#include <string.h>

void um7_init(um7_t *u) { memset(u, 0, sizeof *u); }

static uint8_t data_len(uint8_t pt)
{
    if (!(pt & 0x80))
        return 0;
    if (pt & 0x40)
        return (uint8_t)(4u * ((pt >> 2) & 0x0F));
    return 4;
}

static void consume(um7_t *u, uint8_t n)
{
    if (n > u->len)
        n = u->len;
    memmove(u->buf, u->buf + n, (size_t)(u->len - n));
    u->len = (uint8_t)(u->len - n);
}

static int16_t scale(float v, float k)
{
    float x = v * k;
    if (x >= 32767.0f) return 32767;
    if (x <= -32768.0f) return -32768;
    return (int16_t)(x >= 0 ? x + 0.5f : x - 0.5f);
}

static int is_finite_f(float v) { return v == v && v - v == 0.0f; }

/* One register of a valid packet; returns 1 if it completed a sample. */
static int reg(um7_t *u, uint8_t addr, uint32_t w, um7_sample_t *out)
{
    float v;
    memcpy(&v, &w, sizeof v); /* IEEE-754 single on both avr-gcc and the host */
    if (addr >= 0x61 && addr <= 0x63) { u->g[addr - 0x61] = v; u->have_g |= (uint8_t)(1u << (addr - 0x61)); }
    else if (addr >= 0x65 && addr <= 0x67) { u->a[addr - 0x65] = v; u->have_a |= (uint8_t)(1u << (addr - 0x65)); }
    else if (addr >= 0x69 && addr <= 0x6B) { u->m[addr - 0x69] = v; u->have_m |= (uint8_t)(1u << (addr - 0x69)); }
    else return 0;
    /* The gyro Z register completes a sample (the UM7 sends gyro last in a broadcast). */
    if (addr != 0x63)
        return 0;
    if (u->have_g != 7 || u->have_a != 7 || u->have_m != 7)
        return 0;
    u->have_g = u->have_a = u->have_m = 0;
    for (int i = 0; i < 3; i++)
        if (!is_finite_f(u->g[i]) || !is_finite_f(u->a[i]) || !is_finite_f(u->m[i])) {
            u->rejected_samples++;
            return 0;
        }
    /* UM7 axes (x forward, y right, z down) -> rig axes (x forward, y left, z up). */
    static const float sign[3] = {1.0f, -1.0f, -1.0f};
    for (int i = 0; i < 3; i++) {
        out->gyro[i] = scale(sign[i] * u->g[i], 16.0f);
        out->accel[i] = scale(sign[i] * u->a[i], 100.0f);
        out->mag[i] = scale(sign[i] * u->m[i], 480.0f); /* unit-normalised x 48 uT, 0.1 uT */
    }
    return 1;
}

int um7_push(um7_t *u, uint8_t b, um7_sample_t *out)
{
    int done = 0;
    if (u->len >= sizeof u->buf)
        consume(u, 1); /* cannot happen (a packet is at most 67 bytes); stay in bounds anyway */
    u->buf[u->len++] = b;
    for (;;) {
        /* Drop bytes that cannot start a header; keep a partial "sn" at the end. */
        uint8_t i = 0;
        while (i < u->len) {
            uint8_t k = (uint8_t)(u->len - i < 3 ? u->len - i : 3);
            if (memcmp(u->buf + i, "snp", k) == 0)
                break;
            i++;
        }
        consume(u, i);
        if (u->len < 5)
            return done;
        uint8_t need = (uint8_t)(7u + data_len(u->buf[3]));
        if (u->len < need)
            return done;
        uint16_t sum = 0;
        for (uint8_t j = 0; j < need - 2; j++)
            sum = (uint16_t)(sum + u->buf[j]);
        uint16_t chk = (uint16_t)((u->buf[need - 2] << 8) | u->buf[need - 1]);
        if (sum != chk) {
            u->rejected_packets++;
            consume(u, 1); /* resume one byte after the rejected 's' */
            continue;
        }
        u->valid_packets++;
        uint8_t pt = u->buf[3], addr = u->buf[4], n = data_len(pt);
        if (!(pt & 0x02)) /* hidden registers are another space: not sensor data */
            for (uint8_t j = 0; j + 4 <= n; j += 4) {
                const uint8_t *d = u->buf + 5 + j;
                uint32_t w = ((uint32_t)d[0] << 24) | ((uint32_t)d[1] << 16) | ((uint32_t)d[2] << 8) | d[3];
                if (reg(u, (uint8_t)(addr + j / 4), w, out))
                    done = 1;
            }
        consume(u, need);
    }
}

int um7_build_packet(uint8_t *out, uint8_t pt, uint8_t addr, const uint8_t *data, uint8_t n)
{
    uint16_t sum = 0;
    int k = 0;
    if (n > 60)
        n = 60;
    out[k++] = 's'; out[k++] = 'n'; out[k++] = 'p'; out[k++] = pt; out[k++] = addr;
    for (uint8_t i = 0; i < n; i++)
        out[k++] = data[i];
    for (int i = 0; i < k; i++)
        sum = (uint16_t)(sum + out[i]);
    out[k++] = (uint8_t)(sum >> 8);
    out[k++] = (uint8_t)sum;
    return k;
}
