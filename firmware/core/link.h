/* The serial link of the device: the bytes that arrived become frames, the frames replies.
 *
 * Frames are acted on in the order they arrive, but for one rule (docs/protocol.md): an
 * ESTOP is acted on before everything else that arrived with it — in the same service
 * call — and a RESET or ENABLE that arrived before it is refused (LATCHED), never acted on
 * after it. A reply that does not fit the transmit buffer (the host does not read) is
 * dropped and counted: output never blocks input. */
#ifndef MANIP_LINK_H
#define MANIP_LINK_H

#include <stddef.h>
#include <stdint.h>

#include "device.h"
#include "protocol.h"

/* Where the bytes come from and go: the HAL's receive and transmit buffers. */
struct link_io {
    /* the byte `offset` places after the oldest unread one; false when there is none */
    bool (*peek)(size_t offset, uint8_t *byte);
    /* forget the oldest `count` bytes */
    void (*consume)(size_t count);
    /* queue `length` bytes for sending, all or none; false when they do not fit */
    bool (*send)(const uint8_t *bytes, size_t length);
};

struct link {
    struct decoder decoder;
    struct message message;         /* the frame being acted on */
    struct reply reply;
    uint8_t wire[MAX_WIRE_FRAME + 1]; /* a reply's encoding */
    uint32_t frames, refused, dropped_replies;
};

void link_init(struct link *l);

/* Act on every complete frame that has arrived; returns the number of frames. */
unsigned link_service(struct link *l, struct device *d, const struct link_io *io);

#endif
