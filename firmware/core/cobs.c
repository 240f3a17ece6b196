#include "cobs.h"

size_t cobs_encode(const uint8_t *in, size_t length, uint8_t *out)
{
    size_t code_at = 0; /* where the code byte of the present block goes */
    size_t written = 1;
    uint8_t code = 1;
    for (size_t i = 0; i < length; i++) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = written++;
            code = 1;
            continue;
        }
        out[written++] = in[i];
        if (++code == 0xFF) { /* a full block of 254 data bytes: no implied zero after it */
            out[code_at] = code;
            code_at = written++;
            code = 1;
        }
    }
    out[code_at] = code;
    return written;
}

int cobs_decode(const uint8_t *in, size_t length, uint8_t *out, size_t capacity)
{
    const uint8_t *end = in + length;
    uint8_t *const first = out, *const limit = out + capacity;
    while (in < end) {
        uint8_t code = *in++;
        if (code == 0 || (size_t)(code - 1) > (size_t)(end - in) || (size_t)(code - 1) > (size_t)(limit - out))
            return -1;
        for (const uint8_t *block_end = in + code - 1; in < block_end;) {
            uint8_t byte = *in++;
            if (byte == 0) /* a frame holds no zero: 0x00 delimits frames */
                return -1;
            *out++ = byte;
        }
        /* a block shorter than 254 data bytes implies a zero, except at the very end */
        if (code != 0xFF && in < end) {
            if (out >= limit)
                return -1;
            *out++ = 0;
        }
    }
    return (int)(out - first);
}
