/* The serial protocol of docs/protocol.md (version 3): message types, flags, error codes,
 * little-endian fields, and the framing — COBS(payload | crc16) 0x00 — in both directions.
 * The reference implementation is src/manip/arm/protocol.py. */
#ifndef MANIP_PROTOCOL_H
#define MANIP_PROTOCOL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define PROTOCOL_VERSION 3
#define MAX_FRAME 512                 /* bytes of payload + CRC; longer frames are corrupt */
#define MAX_BODY (MAX_FRAME - 3 - 2)  /* after type, seq and the CRC */
#define MAX_WIRE_FRAME (MAX_FRAME + 3) /* COBS of MAX_FRAME bytes; the decoder's limit too */
#define MAX_ERROR_TEXT 200

enum msg_type {
    MSG_HELLO = 0x01,
    MSG_HEARTBEAT = 0x02,
    MSG_ENABLE = 0x03,
    MSG_DISABLE = 0x04,
    MSG_ESTOP = 0x05,
    MSG_STOP = 0x06,
    MSG_RESET = 0x07,
    MSG_VOLTAGES = 0x10,
    MSG_SETPOINTS = 0x11,
    MSG_REPLAN = 0x12,
    MSG_HELLO_REPLY = 0x81,
    MSG_STATE = 0x82,
    MSG_ERROR = 0x83,
};

enum mode { MODE_DIRECT = 0, MODE_STREAMING = 1, MODE_FREE_DRIVE = 2 };

enum flag {
    FLAG_ENABLED = 1u << 0,
    FLAG_STREAMING = 1u << 1,
    FLAG_WATCHDOG = 1u << 2,
    FLAG_ESTOP = 1u << 3,
    FLAG_STOPPING = 1u << 4,
    FLAG_STOPPED = 1u << 5,
    FLAG_LIMIT = 1u << 6,
    FLAG_UNDERRUN = 1u << 7,
    FLAG_SATURATED = 1u << 8,
    FLAG_FAULT = 1u << 9,
    FLAG_FREE_DRIVE = 1u << 10,
};

/* The flags of a latched stop: only RESET clears them. */
#define FLAGS_LATCHED (FLAG_WATCHDOG | FLAG_ESTOP | FLAG_STOPPED | FLAG_STOPPING | FLAG_FAULT)

enum error_code {
    ERR_NONE = 0,
    ERR_BAD_FRAME = 1,
    ERR_BAD_VERSION = 2,
    ERR_NOT_ENABLED = 3,
    ERR_LATCHED = 4,
    ERR_BUFFER_FULL = 5,
    ERR_BAD_REQUEST = 6,
    ERR_STALE = 7,
};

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
