/* The core's codec for Python's ctypes (tests/firmware): the same C that the
 * microcontroller runs, fuzzed against the Python reference. */
#include <string.h>

#include "cobs.h"
#include "crc16.h"
#include "device.h"
#include "pid.h"
#include "protocol.h"

size_t fw_cobs_encode(const uint8_t *in, size_t length, uint8_t *out) { return cobs_encode(in, length, out); }

int fw_cobs_decode(const uint8_t *in, size_t length, uint8_t *out, size_t capacity)
{
    return cobs_decode(in, length, out, capacity);
}

uint16_t fw_crc16(const uint8_t *data, size_t length) { return crc16_ccitt_false(data, length); }

size_t fw_encode_frame(uint8_t type, uint16_t seq, const uint8_t *body, size_t length, uint8_t *out)
{
    return encode_frame(type, seq, body, length, out);
}

/* Decodes one whole frame (no delimiter) as the ESTOP watcher does: the record of
 * fw_decode_stream, or 0 when it is corrupt. */
int fw_decode_frame(const uint8_t *raw, size_t length, uint8_t *out)
{
    static uint8_t payload[MAX_FRAME];
    struct message message;
    if (!decode_frame(raw, length, payload, sizeof payload, &message))
        return 0;
    out[0] = message.type;
    put_u16(out + 1, message.seq);
    put_u16(out + 3, message.length);
    memcpy(out + 5, message.body, message.length);
    return 1;
}

/* Feeds `length` bytes to a fresh decoder; the frames it finds go to `out` as records
 * (type u8, seq u16, body length u16, body), as many as fit in `capacity` bytes. Returns
 * the number of frames; `corrupt` gets the decoder's count of dropped frames. */
int fw_decode_stream(const uint8_t *bytes, size_t length, uint8_t *out, size_t capacity, uint16_t *corrupt)
{
    static struct decoder decoder;
    struct message message;
    decoder_init(&decoder);
    int frames = 0;
    size_t used = 0;
    for (size_t i = 0; i < length; i++) {
        if (!decoder_feed(&decoder, bytes[i], &message))
            continue;
        if (used + 5 + message.length > capacity)
            break;
        out[used] = message.type;
        put_u16(out + used + 1, message.seq);
        put_u16(out + used + 3, message.length);
        memcpy(out + used + 5, message.body, message.length);
        used += 5 + message.length;
        frames++;
    }
    *corrupt = decoder.corrupt;
    return frames;
}

/* Runs the core's PID from a fresh start over `steps` periods of inputs (rows of N_JOINTS
 * floats each: reference, measured, feedforward, reference speed), the voltages into `u`:
 * the twin of manip.control.controllers.PID, compared on random inputs by tests/firmware. */
void fw_pid_run(size_t steps, const float *reference, const float *measured, const float *feedforward,
                const float *reference_speed, float *u)
{
    struct pid pid;
    pid_init(&pid);
    for (size_t k = 0; k < steps; k++) {
        size_t at = k * N_JOINTS;
        pid_update(&pid, reference + at, measured + at, feedforward + at, reference_speed + at, u + at);
    }
}

/* The core's device for Python's ctypes (manip.arm.core): the same device the firmware runs,
 * fed frames and encoder counts by a simulator on a clock of ticks, as many as the caller
 * allocates (fw_device_size bytes each). */
size_t fw_device_size(void) { return sizeof(struct device); }

void fw_device_init(struct device *d, uint16_t epoch_seed, const int32_t *counts) { device_init(d, epoch_seed, counts); }

static size_t reply_into(const struct reply *reply, uint8_t *out)
{
    out[0] = reply->type;
    put_u16(out + 1, reply->seq);
    put_u16(out + 3, reply->length);
    memcpy(out + 5, reply->body, reply->length);
    return 5u + reply->length;
}

/* Acts on one decoded frame (type, seq, body); the reply's type, seq and body into `out`
 * (type u8, seq u16, length u16, body), its total length returned. */
size_t fw_device_handle(struct device *d, uint8_t type, uint16_t seq, const uint8_t *body, uint16_t length,
                        uint8_t *out)
{
    struct reply reply;
    const struct message message = {type, seq, length, body};
    device_handle(d, &message, &reply);
    return reply_into(&reply, out);
}

/* The same in parts, as a chip's link asks (device_handle_begin, device_handle_continue): the
 * reply's total length into `out` when it is ready, 0 while the frame's setpoints are still
 * being checked (call fw_device_handle_continue with the same frame). */
size_t fw_device_handle_begin(struct device *d, uint8_t type, uint16_t seq, const uint8_t *body, uint16_t length,
                              uint8_t *out)
{
    struct reply reply;
    const struct message message = {type, seq, length, body};
    return device_handle_begin(d, &message, &reply) ? reply_into(&reply, out) : 0;
}

size_t fw_device_handle_continue(struct device *d, uint8_t type, uint16_t seq, const uint8_t *body, uint16_t length,
                                 uint8_t *out)
{
    struct reply reply;
    const struct message message = {type, seq, length, body};
    return device_handle_continue(d, &message, &reply) ? reply_into(&reply, out) : 0;
}

/* `ticks` control periods on `counts` (rows of N_JOINTS), the voltages into `volts` (rows too). */
void fw_device_tick(struct device *d, const int32_t *counts, float *volts) { device_tick(d, counts, volts); }

uint16_t fw_device_flags(const struct device *d) { return d->flags; }
const char *fw_device_cause(const struct device *d) { return d->cause; }
uint32_t fw_device_ticks(const struct device *d) { return d->ticks; }

/* The device's clock, for a run that starts just before the 32-bit microsecond wrap. */
void fw_device_set_ticks(struct device *d, uint32_t ticks) { d->ticks = ticks; }

/* A simulator's own start: the drives on in `mode` (as ENABLE with the present epoch). */
int fw_device_enable(struct device *d, uint8_t mode)
{
    const char *why;
    return (int)device_enable(d, mode, d->epoch, &why);
}

/* A simulator's device options (manip emulator --watchdog-direct ...): the watchdogs [ticks]
 * and how many setpoints the buffer takes (at most BUFFER_CAPACITY). 0: done; 1: out of range. */
int fw_device_configure(struct device *d, uint32_t watchdog_direct_ticks, uint32_t watchdog_streaming_ticks,
                        uint16_t capacity)
{
    if (watchdog_direct_ticks == 0 || watchdog_streaming_ticks == 0 || capacity == 0 || capacity > BUFFER_CAPACITY)
        return 1;
    d->watchdog_direct_ticks = watchdog_direct_ticks;
    d->watchdog_streaming_ticks = watchdog_streaming_ticks;
    d->capacity = capacity;
    return 0;
}

uint16_t fw_device_capacity(const struct device *d) { return d->capacity; }
uint16_t fw_device_epoch(const struct device *d) { return d->epoch; }
uint16_t fw_device_buffered(const struct device *d) { return d->count; }

/* A lockstep simulator's host silent for too long by the wall clock: the watchdog's stop. */
void fw_device_host_gone(struct device *d)
{
    device_host_gone(d, "watchdog: no frame for too long of wall time in lockstep: the host is gone");
}

/* The link's count of dropped frames, which STATE reports. */
void fw_device_set_corrupt(struct device *d, uint16_t corrupt) { d->corrupt = corrupt; }

/* An ERROR reply without acting (a RESET or ENABLE older than an emergency stop), as
 * fw_device_handle's record. */
size_t fw_device_refuse(struct device *d, uint16_t seq, uint8_t code, const char *text, uint8_t *out)
{
    struct reply reply;
    device_refuse(d, seq, (enum error_code)code, text, &reply);
    out[0] = reply.type;
    put_u16(out + 1, reply.seq);
    put_u16(out + 3, reply.length);
    memcpy(out + 5, reply.body, reply.length);
    return 5u + reply.length;
}

#if KEEP_OUT_COUNT > 0
/* The tool point and the elbow (6 floats) at pose q: the C twin of the host's forward kinematics. */
void fw_arm_points(const float *q, float *p) { device_arm_points(q, (float(*)[3])p); }
#endif

/* The stopping feedforward [V] at q, dq, ddq (rows of N_JOINTS floats), for tests of the
 * device's drive model against the plant's. */
void fw_device_stopping_voltage(const struct device *d, const float *q, const float *dq, const float *ddq, float *u)
{
    device_stopping_feedforward(d, q, dq, ddq, u);
}
