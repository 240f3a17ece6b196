/* CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR
 * (docs/protocol.md, Framing; Python's binascii.crc_hqx(data, 0xFFFF)). */
#ifndef MANIP_CRC16_H
#define MANIP_CRC16_H

#include <stddef.h>
#include <stdint.h>

uint16_t crc16_ccitt_false(const uint8_t *data, size_t length);

#endif
