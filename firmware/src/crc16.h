/* crc16.h — CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no xorout), the
 * frame check of link protocol v2 (docs/link-protocol.md). Portable C: no hardware access. */
#ifndef DTRAS_CRC16_H
#define DTRAS_CRC16_H
#include <stdint.h>
#include <stddef.h>

uint16_t crc16_update(uint16_t crc, uint8_t b);
uint16_t crc16(const uint8_t *p, size_t n);

#endif
