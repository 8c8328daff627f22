/* quad.h — x4 quadrature decoding from the two channel levels (portable: the AVR pin-change
 * ISR and the host tests share it). Must not touch hardware. Sign: channel A leading B
 * (00 -> 10 -> 11 -> 01 as (A,B)) counts up, i.e. +theta (main-beam end up) / +psi (CCW from
 * above) when wired per docs/hardware.md. */
#ifndef DTRAS_QUAD_H
#define DTRAS_QUAD_H
#include <stdint.h>

typedef struct {
    volatile int32_t count;
    volatile uint8_t state;   /* (A << 1) | B */
    volatile uint16_t errors; /* both channels changed at once: a missed edge */
} quad_t;

static inline void quad_init(quad_t *q, uint8_t a, uint8_t b)
{
    q->count = 0;
    q->errors = 0;
    q->state = (uint8_t)((a << 1) | b);
}

/* New levels of A and B (0/1). Returns the step (-1, 0, +1). */
static inline int8_t quad_update(quad_t *q, uint8_t a, uint8_t b)
{
    /* index: old state << 2 | new state; +1 along 00->10->11->01->00 */
    static const int8_t step[16] = {
        0, -1, +1, 0,
        +1, 0, 0, -1,
        -1, 0, 0, +1,
        0, +1, -1, 0,
    };
    uint8_t s = (uint8_t)((a << 1) | b);
    uint8_t idx = (uint8_t)((q->state << 2) | s);
    int8_t d = step[idx];
    if (d == 0 && s != q->state)
        q->errors++;
    q->count += d;
    q->state = s;
    return d;
}

#endif
