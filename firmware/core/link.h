/* The serial link of the device: the bytes that arrived become frames, the frames replies.
 *
 * Frames are acted on in the order they arrive, but for one rule (docs/protocol.md): an
 * ESTOP is acted on before everything else that arrived with it, and a RESET or ENABLE that
 * arrived before it is refused (LATCHED), never acted on after it. Two readers share the
 * received bytes: the ESTOP watcher looks at every byte as soon as it is there (an ESTOP is
 * a 6-byte frame: nothing else needs decoding that early), and the decoder follows behind
 * at LINK_BYTES_PER_TICK at most, so that no tick does more than a fixed share of the work
 * of a long frame; a SETPOINTS frame's setpoints are checked a few a tick, and until its
 * reply has gone no further frame is decoded (the watcher still acts on an ESTOP). A reply that does not fit the transmit buffer (the host does not read)
 * is dropped and counted: output never blocks input. */
#ifndef MANIP_LINK_H
#define MANIP_LINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "device.h"
#include "protocol.h"

/* bytes decoded per tick at most: about twice what 1 Mbaud brings in a millisecond */
#define LINK_BYTES_PER_TICK 192
/* the longest run of bytes the watcher decodes: an ESTOP is 6 bytes and its delimiter (one
 * with a body of up to 2 bytes fits too; a longer one is acted on when the decoder reaches it) */
#define SHORT_FRAME 8

/* Where the bytes come from and go: the HAL's receive and transmit buffers. */
struct link_io {
    /* the unread bytes that lie in one piece from `offset` places after the oldest one:
     * their count (0 when there are none), and where they start */
    size_t (*span)(size_t offset, const uint8_t **start);
    /* forget the oldest `count` bytes */
    void (*consume)(size_t count);
    /* queue `length` bytes for sending, all or none; false when they do not fit */
    bool (*send)(const uint8_t *bytes, size_t length);
};

struct link {
    struct decoder decoder;
    struct message message;
    struct reply reply;
    uint8_t wire[MAX_WIRE_FRAME + 1]; /* a reply's encoding */
    /* the watcher: how far it has looked, the run of bytes since the last delimiter */
    uint32_t watched, decoded;        /* stream positions (bytes since power-up, wrapping) */
    uint8_t run[SHORT_FRAME], short_payload[SHORT_FRAME];
    uint16_t run_length;
    bool estop_seen;
    uint32_t last_estop_end;          /* the position just after the last ESTOP acted on */
    uint32_t frames, refused, dropped_replies;
    bool checking; /* `message` is a SETPOINTS frame the device is still checking */
};

void link_init(struct link *l);

/* Act on what has arrived: every ESTOP, and the frames in the next LINK_BYTES_PER_TICK
 * bytes; returns the number of frames acted on. */
unsigned link_service(struct link *l, struct device *d, const struct link_io *io);

#endif
