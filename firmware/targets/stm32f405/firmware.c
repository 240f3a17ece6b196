/* The firmware: power up with the drives cut, then every millisecond (SysTick) take the
 * frames that arrived, read the encoders, run the device and drive the bridges. The
 * worst and mean cost of that measured part go to the console every second. */
#include <stdbool.h>
#include <stdint.h>

#include "device.h"
#include "hal.h"
#include "link.h"

static struct device device;
static struct link link;
static const struct link_io io = {link_span, link_consume, link_send};
/* the measured part of the tick, without the link's interrupt (which preempts it: under
 * QEMU the bytes of a frame arrive all at once, on the chip one per 10 us at 1 Mbaud) */
static uint32_t worst_cycles, total_cycles, measured_ticks, core_hz, worst_interrupt, worst_frames, worst_type;

/* `value` in decimal at `out`; returns the end */
static char *decimal(char *out, uint32_t value)
{
    char digits[10];
    int n = 0;
    do {
        digits[n++] = (char)('0' + value % 10u);
        value /= 10u;
    } while (value);
    while (n)
        *out++ = digits[--n];
    return out;
}

static void report(void)
{
    char line[160], *p = line;
    static const char worst[] = "tick: worst ", mean[] = " cycles, mean ", of[] = ", of ", isr[] = "; link interrupt worst ",
                      with[] = " cycles, frames in the worst tick ", last[] = ", the last of type ";
    for (const char *s = worst; *s;)
        *p++ = *s++;
    p = decimal(p, worst_cycles);
    for (const char *s = mean; *s;)
        *p++ = *s++;
    p = decimal(p, total_cycles / measured_ticks);
    for (const char *s = of; *s;)
        *p++ = *s++;
    p = decimal(p, core_hz / CONTROL_RATE_HZ);
    for (const char *s = isr; *s;)
        *p++ = *s++;
    p = decimal(p, worst_interrupt);
    for (const char *s = with; *s;)
        *p++ = *s++;
    p = decimal(p, worst_frames);
    for (const char *s = last; *s;)
        *p++ = *s++;
    p = decimal(p, worst_type);
    *p++ = '\r';
    *p++ = '\n';
    *p = 0;
    console_write(line);
}

static void tick(void)
{
    int32_t counts[N_JOINTS];
    float volts[N_JOINTS];
    uint32_t interrupts = link_interrupt_cycles();
    uint32_t start = cycles_now();
    unsigned frames = link_service(&link, &device, &io);
    motors_read(counts);
    device_tick(&device, counts, volts);
    motors_drive(volts, (device.flags & FLAG_ENABLED) != 0);
    uint32_t spent = cycles_between(start, cycles_now());
    uint32_t interrupted = link_interrupt_cycles() - interrupts;
    spent = spent > interrupted ? spent - interrupted : 0;
    worst_interrupt = interrupted > worst_interrupt ? interrupted : worst_interrupt;
    if (spent > worst_cycles) {
        worst_cycles = spent;
        worst_frames = frames;
        worst_type = frames ? link.message.type : 0;
    }
    total_cycles += spent;
    if (++measured_ticks == CONTROL_RATE_HZ) {
        report();
        total_cycles = measured_ticks = 0;
    }
    motors_between_ticks();
}

int main(void)
{
    int32_t counts[N_JOINTS];
    const float off[N_JOINTS] = {0};
    core_hz = chip_init();
    motors_init();
    motors_drive(off, false);
    motors_read(counts);
    device_init(&device, random_seed(), counts);
    link_init(&link);
#ifdef MANIP_SIMULATED_ARM
    /* the simulated arm starts held, as the Python emulator's; a real one powers up cut */
    const char *why;
    device_enable(&device, MODE_STREAMING, device.epoch, &why);
#endif
    console_write(device_identity);
    console_write("\r\n");
    tick_start(core_hz, tick);
    for (;;)
        __asm volatile("wfi");
}
