#include "protocol.h"

#include <string.h>

#include "cobs.h"
#include "crc16.h"

static bool known_type(uint8_t type) { return MSG_TYPE_KNOWN(type); }

bool decode_frame(const uint8_t *raw, size_t length, uint8_t *payload, size_t capacity, struct message *out)
{
    if (length == 0 || length > MAX_WIRE_FRAME)
        return false;
    int decoded = cobs_decode(raw, length, payload, capacity < MAX_FRAME ? capacity : MAX_FRAME);
    if (decoded < 5) /* type, seq and the CRC at least */
        return false;
    size_t size = (size_t)decoded - 2;
    if (crc16_ccitt_false(payload, size) != get_u16(payload + size) || !known_type(payload[0]))
        return false;
    out->type = payload[0];
    out->seq = get_u16(payload + 1);
    out->length = (uint16_t)(size - 3);
    out->body = payload + 3;
    return true;
}

void decoder_init(struct decoder *d)
{
    memset(d, 0, sizeof *d);
    d->crc = CRC16_INITIAL;
}

static void restart(struct decoder *d)
{
    d->length = d->wire_length = 0;
    d->code = d->left = 0;
    d->bad = false;
    d->crc = CRC16_INITIAL;
}

static inline void push(struct decoder *d, uint8_t byte)
{
    if (d->length >= MAX_FRAME) {
        d->bad = true;
        return;
    }
    d->payload[d->length++] = byte;
    if (d->length > 2) /* the last two bytes are the CRC itself */
        d->crc = crc16_byte(d->crc, d->payload[d->length - 3]);
}

/* The end of a frame: whether it is valid (and then described in `out`). */
static bool frame_end(struct decoder *d, struct message *out)
{
    bool valid = !d->bad && d->left == 0 && d->length >= 5 && get_u16(d->payload + d->length - 2) == d->crc
                 && known_type(d->payload[0]);
    if (valid) {
        out->type = d->payload[0];
        out->seq = get_u16(d->payload + 1);
        out->length = (uint16_t)(d->length - 5);
        out->body = d->payload + 3;
    } else {
        d->corrupt++;
    }
    restart(d);
    return valid;
}

static inline void take(struct decoder *d, uint8_t byte)
{
    if (d->wire_length < 0xFFFF)
        d->wire_length++;
    if (d->wire_length > MAX_WIRE_FRAME)
        d->bad = true;
    if (d->bad)
        return;
    if (d->left == 0) { /* a code byte: the previous block's implied zero comes first */
        if (d->wire_length > 1 && d->code != 0xFF)
            push(d, 0);
        d->code = byte;
        d->left = (uint8_t)(byte - 1);
    } else {
        push(d, byte);
        d->left--;
    }
}

bool decoder_feed(struct decoder *d, uint8_t byte, struct message *out)
{
    if (byte != 0) {
        take(d, byte);
        return false;
    }
    if (d->wire_length == 0)
        return false; /* back-to-back delimiters are a resync, not an error */
    return frame_end(d, out);
}

/* The byte loop of the decoder, its state in locals (the bytes could alias the decoder's
 * fields, so the compiler would otherwise load and store them at every byte). */
size_t decoder_feed_span(struct decoder *d, const uint8_t *bytes, size_t length, struct message *out, bool *valid)
{
    uint16_t size = d->length, wire = d->wire_length, crc = d->crc;
    uint8_t code = d->code, left = d->left;
    bool bad = d->bad;
    uint8_t *payload = d->payload;
    size_t i = 0;
    *valid = false;
    for (; i < length; i++) {
        uint8_t byte = bytes[i];
        if (byte == 0) {
            if (wire == 0)
                continue; /* back-to-back delimiters are a resync, not an error */
            i++;
            break;
        }
        if (wire < 0xFFFF)
            wire++;
        if (wire > MAX_WIRE_FRAME)
            bad = true;
        if (bad)
            continue;
        uint8_t data = byte;
        if (left == 0) { /* a code byte: the previous block's implied zero comes first */
            bool implied = wire > 1 && code != 0xFF;
            code = byte;
            left = (uint8_t)(byte - 1);
            if (!implied)
                continue;
            data = 0;
        } else {
            left--;
        }
        if (size >= MAX_FRAME) {
            bad = true;
            continue;
        }
        payload[size++] = data;
        if (size > 2) /* the last two bytes are the CRC itself */
            crc = crc16_byte(crc, payload[size - 3]);
    }
    d->length = size;
    d->wire_length = wire;
    d->crc = crc;
    d->code = code;
    d->left = left;
    d->bad = bad;
    if (i > 0 && bytes[i - 1] == 0 && wire > 0)
        *valid = frame_end(d, out);
    return i;
}

/* COBS-encodes bytes as they come, so a frame needs no copy of its payload. */
struct cobs_writer {
    uint8_t *out;
    size_t code_at, written;
    uint8_t code;
};

static void cobs_put(struct cobs_writer *w, uint8_t byte)
{
    if (byte == 0) {
        w->out[w->code_at] = w->code;
        w->code_at = w->written++;
        w->code = 1;
        return;
    }
    w->out[w->written++] = byte;
    if (++w->code == 0xFF) {
        w->out[w->code_at] = w->code;
        w->code_at = w->written++;
        w->code = 1;
    }
}

static uint16_t crc_step(uint16_t crc, uint8_t byte)
{
    return crc16_update(crc, &byte, 1);
}

size_t encode_frame(uint8_t type, uint16_t seq, const uint8_t *body, size_t length, uint8_t *out)
{
    if (length > MAX_BODY)
        return 0;
    struct cobs_writer w = {out, 0, 1, 1};
    const uint8_t header[3] = {type, (uint8_t)seq, (uint8_t)(seq >> 8)};
    uint16_t crc = CRC16_INITIAL;
    for (int i = 0; i < 3; i++) {
        crc = crc_step(crc, header[i]);
        cobs_put(&w, header[i]);
    }
    crc = crc16_update(crc, body, length);
    for (size_t i = 0; i < length; i++)
        cobs_put(&w, body[i]);
    cobs_put(&w, (uint8_t)crc);
    cobs_put(&w, (uint8_t)(crc >> 8));
    out[w.code_at] = w.code;
    out[w.written++] = 0;
    return w.written;
}
