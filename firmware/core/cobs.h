/* COBS, consistent overhead byte stuffing: a frame without zero bytes, so that 0x00 can
 * delimit frames on the wire (docs/protocol.md, Framing). */
#ifndef MANIP_COBS_H
#define MANIP_COBS_H

#include <stddef.h>
#include <stdint.h>

/* The largest encoding of `length` bytes: one code byte per 254 data bytes, plus one. */
#define COBS_MAX_ENCODED(length) ((length) + (length) / 254 + 1)

/* Encodes `length` bytes of `in` into `out` (room for COBS_MAX_ENCODED(length) bytes);
 * returns the encoded length. No delimiter is written. */
size_t cobs_encode(const uint8_t *in, size_t length, uint8_t *out);

/* Decodes `length` bytes of `in` (no delimiter) into `out` (room for `capacity` bytes).
 * Returns the decoded length, or -1 for a malformed encoding (a zero byte inside, a code
 * that runs past the end) or one that would not fit. */
int cobs_decode(const uint8_t *in, size_t length, uint8_t *out, size_t capacity);

#endif
