/* The host build's device: the firmware's core and the simulated arm behind a
 * pseudo-terminal, ticking in real time on Linux — the firmware's behaviour without a
 * microcontroller (`manip emulator --firmware host`). Prints the terminal's path as its
 * first line, as `manip emulator` does; ends on SIGTERM or SIGINT. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "device.h"
#include "link.h"
#include "plant.h"

/* Everything the pseudo-terminal holds and more (it takes about 20 KiB): the link's watcher
 * sees an emergency stop behind any flood a host can write at once. A chip's ring is
 * smaller, and its line slower than its decoder. */
#define RX_CAPACITY 65536

static volatile sig_atomic_t running = 1;
static int port = -1;
static uint8_t rx[RX_CAPACITY];
static size_t rx_length;

static void on_signal(int signal_number)
{
    (void)signal_number;
    running = 0;
}

static void receive(void)
{
    while (rx_length < RX_CAPACITY) {
        ssize_t n = read(port, rx + rx_length, RX_CAPACITY - rx_length);
        if (n <= 0)
            return;
        rx_length += (size_t)n;
    }
}

static size_t span(size_t offset, const uint8_t **start)
{
    *start = rx + offset;
    return offset < rx_length ? rx_length - offset : 0;
}

static void consume(size_t count)
{
    memmove(rx, rx + count, rx_length - count);
    rx_length -= count;
}

static bool send(const uint8_t *bytes, size_t length)
{
    ssize_t n = write(port, bytes, length);
    return n == (ssize_t)length; /* a host that does not read: the reply is dropped */
}

static double seconds(const struct timespec *t) { return (double)t->tv_sec + 1e-9 * (double)t->tv_nsec; }

static void add_us(struct timespec *t, long us)
{
    t->tv_nsec += us * 1000L;
    while (t->tv_nsec >= 1000000000L) {
        t->tv_nsec -= 1000000000L;
        t->tv_sec++;
    }
}

static uint16_t random_epoch(void)
{
    uint16_t seed = 0;
    int fd = open("/dev/urandom", O_RDONLY);
    if (fd >= 0) {
        if (read(fd, &seed, sizeof seed) != (ssize_t)sizeof seed)
            seed = (uint16_t)time(NULL);
        close(fd);
    }
    return seed;
}

int main(void)
{
    port = posix_openpt(O_RDWR | O_NOCTTY);
    if (port < 0 || grantpt(port) || unlockpt(port)) {
        perror("manip-fw-host: no pseudo-terminal");
        return 1;
    }
    struct termios raw;
    tcgetattr(port, &raw);
    cfmakeraw(&raw);
    tcsetattr(port, TCSANOW, &raw);
    int slave = open(ptsname(port), O_RDWR | O_NOCTTY); /* kept open: no hang-up while the host reconnects */
    if (slave >= 0) {
        tcgetattr(slave, &raw);
        cfmakeraw(&raw);
        tcsetattr(slave, TCSANOW, &raw);
    }
    fcntl(port, F_SETFL, fcntl(port, F_GETFL) | O_NONBLOCK);
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);

    static struct device device;
    static struct link link;
    static struct plant plant;
    const float q0[N_JOINTS] = {0};
    int32_t counts[N_JOINTS];
    float volts[N_JOINTS];
    const char *why;
    plant_init(&plant, q0);
    plant_counts(&plant, counts);
    device_init(&device, random_epoch(), counts);
    link_init(&link);
    /* the simulated arm starts held, as the Python emulator's: a real one powers up cut */
    device_enable(&device, MODE_STREAMING, device.epoch, &why);
    const struct link_io io = {span, consume, send};

    printf("%s\n", ptsname(port));
    fflush(stdout);
    fprintf(stderr, "manip-fw-host: %s on %s, %d Hz; Ctrl-C to stop\n", device_identity, ptsname(port),
            CONTROL_RATE_HZ);

    struct timespec deadline, now;
    clock_gettime(CLOCK_MONOTONIC, &deadline);
    unsigned long late = 0;
    while (running) {
        receive();
        link_service(&link, &device, &io);
        plant_counts(&plant, counts);
        device_tick(&device, counts, volts);
        plant_advance(&plant, volts, TICK_S, 2);
        add_us(&deadline, TICK_US);
        clock_gettime(CLOCK_MONOTONIC, &now);
        if (seconds(&now) > seconds(&deadline) + (double)TICK_S) {
            late++;
            continue; /* behind: catch up without sleeping */
        }
        for (;;) { /* until the next tick, answer frames as soon as they arrive */
            clock_gettime(CLOCK_MONOTONIC, &now);
            double remaining = seconds(&deadline) - seconds(&now);
            if (remaining <= 0)
                break;
            struct pollfd wait = {port, POLLIN, 0};
            int timeout_ms = (int)(remaining * 1000.0);
            if (poll(&wait, 1, timeout_ms) > 0 && (wait.revents & POLLIN)) {
                receive();
                link_service(&link, &device, &io);
            } else if (timeout_ms == 0) {
                clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, NULL);
                break;
            }
        }
    }
    fprintf(stderr, "manip-fw-host: %lu frames, %u corrupt dropped, %lu refused, %lu replies dropped, %lu late ticks\n",
            (unsigned long)link.frames, device.corrupt, (unsigned long)link.refused,
            (unsigned long)link.dropped_replies, late);
    return 0;
}
