/* fuzz_one.h — the property both fuzz drivers check on one input, mirroring
 * fuzz/fuzz_targets/link_decoder.rs: the first byte picks a chunk size (the C decoder takes
 * bytes one at a time, so chunking cannot matter; it is kept for a like-for-like replay),
 * every message handed out is counted in frames_ok, and the decoder never leaves its buffer.
 * The same bytes also go through the rig logic: the outputs must never exceed the ceiling,
 * and must be zero whenever the rig is disarmed. Must not allocate per input. */
#ifndef DTRAS_FUZZ_ONE_H
#define DTRAS_FUZZ_ONE_H
#include "../src/link.h"
#include "../src/rig.h"
#include <stdlib.h>

typedef struct { unsigned long inputs, bytes, msgs, crc, malformed, ignored, dropped; } fuzz_totals_t;

static void fuzz_sink(void *ctx, const uint8_t *f, size_t n) { (void)ctx; (void)f; (void)n; }

static void fuzz_one(const uint8_t *data, size_t n, fuzz_totals_t *tot)
{
    size_t cut = n ? (size_t)(data[0] % 32u) + 1u : 1u;
    link_decoder_t d;
    link_decoder_init(&d);
    unsigned long msgs = 0;
    for (size_t i = 0; i < n; i += cut)
        for (size_t k = i; k < i + cut && k < n; k++) {
            uint8_t s;
            link_msg_t m;
            if (link_decoder_push(&d, data[k], &s, &m) == LINK_MSG)
                msgs++;
            if (d.len > sizeof d.buf)
                abort();
        }
    if (msgs != d.stats.frames_ok)
        abort();
    static rig_t r;
    static const rig_config_t cfg = {RIG_DEFAULT_CEILING, RIG_DEFAULT_TELEMETRY_HZ};
    rig_init(&r, &cfg, fuzz_sink, NULL, 0);
    uint32_t t = 0;
    for (size_t k = 0; k < n; k++) {
        rig_rx_byte(&r, data[k], t);
        t += 200; /* 200 us a byte: long inputs also exercise the watchdog */
        rig_poll(&r, t, 0, 0);
        for (int i = 0; i < 4; i++)
            if (r.output[i] > cfg.duty_ceiling || (!r.armed && r.output[i] != 0))
                abort();
    }
    tot->inputs++;
    tot->bytes += n;
    tot->msgs += msgs;
    tot->crc += d.stats.crc_errors;
    tot->malformed += d.stats.malformed;
    tot->ignored += d.stats.ignored;
    tot->dropped += d.stats.dropped;
}
#endif
