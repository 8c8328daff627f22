/* cobs.h — Consistent Overhead Byte Stuffing into caller buffers (link protocol framing).
 * Portable C, no allocation, no hardware. Mirrors src/link/cobs.rs byte for byte. */
#ifndef DTRAS_COBS_H
#define DTRAS_COBS_H
#include <stdint.h>
#include <stddef.h>

/* Encode src[0..n) into dst (no delimiter). Returns the length, or -1 if dst (cap bytes) is
 * too small (needs n + n/254 + 1). */
int cobs_encode(const uint8_t *src, size_t n, uint8_t *dst, size_t cap);
/* Decode one block (no delimiter) into dst. Returns the length, or -1 if malformed (a zero
 * byte, a code running past the end) or longer than cap. */
int cobs_decode(const uint8_t *src, size_t n, uint8_t *dst, size_t cap);

#endif
