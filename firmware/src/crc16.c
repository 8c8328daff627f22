/* crc16.c — CRC-16/CCITT-FALSE with a 16-entry nibble table (32 bytes; a bitwise CRC of a
 * 43-byte telemetry body took ~170 us on the AVR and showed as telemetry jitter, a byte table
 * would cost 512 bytes of RAM). Must not touch hardware or allocate. */
#include "crc16.h"

/* Nibble table: T[i] = i << 12 pushed through four shift/xor steps. */
static const uint16_t T[16] = {
    0x0000, 0x1021, 0x2042, 0x3063, 0x4084, 0x50a5, 0x60c6, 0x70e7,
    0x8108, 0x9129, 0xa14a, 0xb16b, 0xc18c, 0xd1ad, 0xe1ce, 0xf1ef,
};

uint16_t crc16_update(uint16_t crc, uint8_t b)
{
    crc = (uint16_t)((crc << 4) ^ T[(crc >> 12) ^ (b >> 4)]);
    crc = (uint16_t)((crc << 4) ^ T[(crc >> 12) ^ (b & 0x0Fu)]);
    return crc;
}

uint16_t crc16(const uint8_t *p, size_t n)
{
    uint16_t crc = 0xFFFFu;
    while (n--)
        crc = crc16_update(crc, *p++);
    return crc;
}
