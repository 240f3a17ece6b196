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
    size_t read = 0;
    size_t written = 0;
    while (read < length) {
        uint8_t code = in[read++];
        if (code == 0)
            return -1;
        for (uint8_t k = 1; k < code; k++) {
            if (read >= length || in[read] == 0 || written >= capacity)
                return -1;
            out[written++] = in[read++];
        }
        /* a block shorter than 254 data bytes implies a zero, except at the very end */
        if (code != 0xFF && read < length) {
            if (written >= capacity)
                return -1;
            out[written++] = 0;
        }
    }
    return (int)written;
}
