/* The serial protocol of docs/protocol.md: little-endian fields and the framing —
 * COBS(payload | crc16) 0x00 — in both directions. Its version, sizes, message types, modes,
 * flags and error codes are generated from src/manip/arm/protocol.py (manip_protocol.h);
 * that module is the reference implementation of the codec too. */
#ifndef MANIP_PROTOCOL_H
#define MANIP_PROTOCOL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "manip_protocol.h"

/* One decoded frame: its type, sequence number and body. The body points into the
 * buffer that decoded it (a decoder's, valid until its next byte). */
struct message {
    uint8_t type;
    uint16_t seq;
    uint16_t length;
    const uint8_t *body;
};

/* Little-endian fields. */
static inline uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline int16_t get_i16(const uint8_t *p) { return (int16_t)get_u16(p); }
static inline uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline int32_t get_i32(const uint8_t *p) { return (int32_t)get_u32(p); }
static inline uint8_t *put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    return p + 2;
}
static inline uint8_t *put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (uint8_t)(v >> (8 * i));
    return p + 4;
}

/* Splits a byte stream into frames, decoding COBS and the CRC byte by byte as they come,
 * so a long frame costs the same small work in every tick it takes to arrive. At each 0x00
 * the frame is checked (COBS, length, CRC, known type); corrupt frames are dropped and
 * counted, and the decoder is in sync again at the next 0x00. */
struct decoder {
    uint8_t payload[MAX_FRAME]; /* type | seq | body | crc, decoded so far */
    uint16_t length;            /* payload bytes */
    uint16_t wire_length;       /* encoded bytes since the last delimiter */
    uint8_t code;               /* the COBS code of the present block */
    uint8_t left;               /* its data bytes still to come */
    bool bad;                   /* the present frame is corrupt: dropped at its delimiter */
    uint16_t crc;               /* of payload[0 .. length - 3] */
    uint16_t corrupt;           /* frames dropped */
};

void decoder_init(struct decoder *d);

/* Feeds one byte; returns true when it completed a valid frame, described in `out` (whose
 * body points into the decoder, valid until the next byte). */
bool decoder_feed(struct decoder *d, uint8_t byte, struct message *out);

/* Feeds `bytes` up to the end of the next frame (its delimiter included) or all of them;
 * returns how many it took, and whether they completed a valid frame, in `valid`. */
size_t decoder_feed_span(struct decoder *d, const uint8_t *bytes, size_t length, struct message *out, bool *valid);

/* Checks and decodes one whole frame without its delimiter into `payload` (room for
 * `capacity` bytes): true and `out` filled, or false. */
bool decode_frame(const uint8_t *raw, size_t length, uint8_t *payload, size_t capacity, struct message *out);

/* The wire bytes of a frame, delimiter included, into `out` (room for MAX_WIRE_FRAME + 1);
 * returns their count, or 0 when the body is too long for a frame. */
size_t encode_frame(uint8_t type, uint16_t seq, const uint8_t *body, size_t length, uint8_t *out);

#endif
