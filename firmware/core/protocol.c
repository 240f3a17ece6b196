#include "protocol.h"

#include <string.h>

#include "cobs.h"
#include "crc16.h"

static bool known_type(uint8_t type)
{
    switch (type) {
    case MSG_HELLO: case MSG_HEARTBEAT: case MSG_ENABLE: case MSG_DISABLE: case MSG_ESTOP:
    case MSG_STOP: case MSG_RESET: case MSG_VOLTAGES: case MSG_SETPOINTS: case MSG_REPLAN:
    case MSG_HELLO_REPLY: case MSG_STATE: case MSG_ERROR:
        return true;
    default:
        return false;
    }
}

bool decode_frame(const uint8_t *raw, size_t length, struct message *out)
{
    uint8_t *payload = out->payload;
    if (length == 0 || length > MAX_WIRE_FRAME)
        return false;
    int decoded = cobs_decode(raw, length, payload, sizeof out->payload);
    if (decoded < 5) /* type, seq and the CRC at least */
        return false;
    size_t size = (size_t)decoded - 2;
    if (crc16_ccitt_false(payload, size) != get_u16(payload + size))
        return false;
    if (!known_type(payload[0]))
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
}

bool decoder_feed(struct decoder *d, uint8_t byte, struct message *out)
{
    if (byte != 0) {
        if (d->length < sizeof d->raw) {
            d->raw[d->length++] = byte;
        } else if (!d->overflow) { /* garbage with no delimiter: dropped, counted once */
            d->overflow = true;
            d->corrupt++;
        }
        return false;
    }
    uint16_t length = d->length;
    bool overflow = d->overflow;
    d->length = 0;
    d->overflow = false;
    if (overflow || length == 0) /* back-to-back delimiters are a resync, not an error */
        return false;
    if (decode_frame(d->raw, length, out))
        return true;
    d->corrupt++;
    return false;
}

size_t encode_frame(uint8_t type, uint16_t seq, const uint8_t *body, size_t length, uint8_t *out)
{
    uint8_t payload[MAX_FRAME];
    if (length > MAX_BODY)
        return 0;
    payload[0] = type;
    put_u16(payload + 1, seq);
    memcpy(payload + 3, body, length);
    put_u16(payload + 3 + length, crc16_ccitt_false(payload, 3 + length));
    size_t written = cobs_encode(payload, 5 + length, out);
    out[written++] = 0;
    return written;
}
