/* CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR
 * (docs/protocol.md, Framing; Python's binascii.crc_hqx(data, 0xFFFF)). */
#ifndef MANIP_CRC16_H
#define MANIP_CRC16_H

#include <stddef.h>
#include <stdint.h>

#define CRC16_INITIAL 0xFFFFu

/* Entry b: b << 8 shifted eight times through the polynomial. */
extern const uint16_t CRC16_TABLE[256];

/* The CRC so far carried on over one more byte. */
static inline uint16_t crc16_byte(uint16_t crc, uint8_t byte)
{
    return (uint16_t)((crc << 8) ^ CRC16_TABLE[((crc >> 8) ^ byte) & 0xFFu]);
}

/* The CRC of `data`. */
uint16_t crc16_ccitt_false(const uint8_t *data, size_t length);

/* The CRC so far, `crc`, carried on over `length` more bytes (start from CRC16_INITIAL). */
uint16_t crc16_update(uint16_t crc, const uint8_t *data, size_t length);

#endif
