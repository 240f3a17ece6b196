#include "link.h"

#include <string.h>

void link_init(struct link *l)
{
    memset(l, 0, sizeof *l);
    decoder_init(&l->decoder);
}

static void send_reply(struct link *l, const struct link_io *io)
{
    size_t length = encode_frame(l->reply.type, l->reply.seq, l->reply.body, l->reply.length, l->wire);
    if (l->reply.type == MSG_ERROR && l->reply.body[0] != ERR_BAD_FRAME && l->reply.body[0] != ERR_BAD_VERSION)
        l->refused++;
    if (length == 0 || !io->send(l->wire, length))
        l->dropped_replies++;
}

/* Whether the watcher decoded this frame too: its wire form (COBS of type, seq, body, CRC)
 * fits SHORT_FRAME. A longer ESTOP (a body of 3 bytes or more) is the decoder's to act on. */
static bool watched_frame(const struct message *m)
{
    return 1u + 3u + m->length + 2u <= SHORT_FRAME;
}

/* The watcher: every byte that arrived since it last looked; an ESTOP is acted on now. */
static unsigned watch(struct link *l, struct device *d, const struct link_io *io)
{
    unsigned acted = 0;
    const uint8_t *bytes;
    size_t n;
    while ((n = io->span(l->watched - l->decoded, &bytes)) > 0) {
        l->watched += (uint32_t)n;
        const uint8_t *end = bytes + n;
        while (bytes < end) {
            const uint8_t *zero = memchr(bytes, 0, (size_t)(end - bytes));
            size_t piece = (size_t)((zero ? zero : end) - bytes);
            if (l->run_length + piece <= SHORT_FRAME)
                memcpy(l->run + l->run_length, bytes, piece);
            l->run_length = (uint16_t)(l->run_length + piece > SHORT_FRAME ? SHORT_FRAME + 1 : l->run_length + piece);
            if (!zero)
                break;
            struct message m;
            if (l->run_length <= SHORT_FRAME
                && decode_frame(l->run, l->run_length, l->short_payload, sizeof l->short_payload, &m)
                && m.type == MSG_ESTOP) {
                device_handle(d, &m, &l->reply);
                send_reply(l, io);
                l->estop_seen = true;
                l->last_estop_end = l->watched - (uint32_t)(end - zero) + 1u;
                acted++;
            }
            l->run_length = 0;
            bytes = zero + 1;
        }
    }
    return acted;
}

unsigned link_service(struct link *l, struct device *d, const struct link_io *io)
{
    unsigned frames = watch(l, d, io);
    if (l->checking) { /* a SETPOINTS frame's checks go on; nothing more is decoded until it is answered */
        if (device_handle_continue(d, &l->message, &l->reply)) {
            l->checking = false;
            send_reply(l, io);
        }
        d->corrupt = l->decoder.corrupt;
        return frames;
    }
    /* the decoder never passes the watcher: bytes that arrive from here on (the receive
     * interrupt does not wait) are the watcher's first, at the next service */
    size_t budget = l->watched - l->decoded;
    budget = budget < LINK_BYTES_PER_TICK ? budget : LINK_BYTES_PER_TICK;
    size_t taken = 0;
    const uint8_t *bytes;
    size_t n;
    while (taken < budget && (n = io->span(taken, &bytes)) > 0) {
        n = n < budget - taken ? n : budget - taken;
        for (size_t i = 0; i < n;) {
            bool valid;
            i += decoder_feed_span(&l->decoder, bytes + i, n - i, &l->message, &valid);
            if (!valid)
                continue;
            uint32_t frame_end = l->decoded + (uint32_t)(taken + i);
            uint8_t type = l->message.type;
            l->frames++;
            if (type == MSG_ESTOP && watched_frame(&l->message))
                continue; /* the watcher acted on it when it came */
            frames++;
            bool before_estop = l->estop_seen && (int32_t)(l->last_estop_end - frame_end) > 0;
            if (before_estop && (type == MSG_RESET || type == MSG_ENABLE))
                device_refuse(d, l->message.seq, ERR_LATCHED, "sent before an emergency stop: not acted on", &l->reply);
            else if (!device_handle_begin(d, &l->message, &l->reply)) {
                l->checking = true; /* answered at a later tick: the decoder stops here */
                taken += i;
                break;
            }
            send_reply(l, io);
        }
        if (l->checking)
            break;
        taken += n;
    }
    io->consume(taken);
    l->decoded += (uint32_t)taken;
    d->corrupt = l->decoder.corrupt;
    return frames;
}
