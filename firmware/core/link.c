#include "link.h"

#include <string.h>

void link_init(struct link *l)
{
    memset(l, 0, sizeof *l);
    decoder_init(&l->decoder);
}

static void send_reply(struct link *l, struct device *d, const struct link_io *io)
{
    size_t length = encode_frame(l->reply.type, l->reply.seq, l->reply.body, l->reply.length, l->wire);
    if (l->reply.type == MSG_ERROR && l->reply.body[0] != ERR_BAD_FRAME && l->reply.body[0] != ERR_BAD_VERSION)
        l->refused++;
    if (length == 0 || !io->send(l->wire, length))
        l->dropped_replies++;
    (void)d;
}

unsigned link_service(struct link *l, struct device *d, const struct link_io *io)
{
    /* First pass, on a copy of the decoder, without consuming: act on every ESTOP at once
     * and note the position of the last one. */
    static struct decoder scan; /* static: a second decoder on the stack is half a kB */
    scan = l->decoder;
    size_t available = 0;
    unsigned frames = 0, last_estop = 0;
    bool estop = false;
    uint8_t byte;
    while (io->peek(available, &byte)) {
        available++;
        if (decoder_feed(&scan, byte, &l->message)) {
            frames++;
            if (l->message.type == MSG_ESTOP) {
                estop = true;
                last_estop = frames;
                device_handle(d, &l->message, &l->reply);
                send_reply(l, d, io);
            }
        }
    }
    /* Second pass, consuming: everything else in order. */
    unsigned index = 0;
    for (size_t k = 0; k < available; k++) {
        io->peek(0, &byte);
        io->consume(1);
        if (!decoder_feed(&l->decoder, byte, &l->message))
            continue;
        index++;
        l->frames++;
        uint8_t type = l->message.type;
        if (type == MSG_ESTOP)
            continue; /* acted on in the first pass */
        if (estop && index < last_estop && (type == MSG_RESET || type == MSG_ENABLE))
            device_refuse(d, l->message.seq, ERR_LATCHED, "sent before an emergency stop: not acted on", &l->reply);
        else
            device_handle(d, &l->message, &l->reply);
        send_reply(l, d, io);
    }
    d->corrupt = l->decoder.corrupt;
    return frames;
}
