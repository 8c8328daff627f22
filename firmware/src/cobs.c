/* cobs.c — COBS encode/decode (see cobs.h). Must not allocate, touch hardware, or read or
 * write outside the given buffers on any input. */
#include "cobs.h"

int cobs_encode(const uint8_t *src, size_t n, uint8_t *dst, size_t cap)
{
    size_t code_i = 0, out = 1;
    uint8_t code = 1;
    if (cap == 0)
        return -1;
    for (size_t i = 0; i < n; i++) {
        uint8_t b = src[i];
        if (b == 0) {
            dst[code_i] = code;
            code_i = out++;
            code = 1;
            if (out > cap)
                return -1;
        } else {
            if (out >= cap)
                return -1;
            dst[out++] = b;
            if (++code == 0xFF) {
                dst[code_i] = code;
                code_i = out++;
                code = 1;
                if (code_i >= cap)
                    return -1;
            }
        }
    }
    if (code_i >= cap)
        return -1;
    dst[code_i] = code;
    return (int)out;
}

int cobs_decode(const uint8_t *src, size_t n, uint8_t *dst, size_t cap)
{
    size_t i = 0, out = 0;
    while (i < n) {
        uint8_t code = src[i++];
        if (code == 0)
            return -1;
        for (uint8_t k = 1; k < code; k++) {
            if (i >= n || src[i] == 0 || out >= cap)
                return -1;
            dst[out++] = src[i++];
        }
        /* A code below 0xFF implies a zero, except at the very end of the block. */
        if (code < 0xFF && i < n) {
            if (out >= cap)
                return -1;
            dst[out++] = 0;
        }
    }
    return (int)out;
}
