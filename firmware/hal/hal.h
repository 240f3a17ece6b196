/* What the firmware needs of the chip and the arm, between the portable core and a target:
 * the 1 kHz tick, the host link's buffers, a cycle counter, a random seed, the console,
 * and the arm — encoder counts in, voltages out (PWM duty and direction per joint). */
#ifndef MANIP_HAL_H
#define MANIP_HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "manip_config.h"

/* chip.c: clocks (168 MHz), the link (USART1) and console (USART2), the cycle counter */
uint32_t chip_init(void);                        /* returns the core clock [Hz] */
void tick_start(uint32_t core_hz, void (*tick)(void)); /* calls `tick` at CONTROL_RATE_HZ */
size_t link_span(size_t offset, const uint8_t **start);
void link_consume(size_t count);
bool link_send(const uint8_t *bytes, size_t length);
void console_write(const char *text);            /* best effort, never blocks */
uint32_t cycles_now(void);                       /* core cycles, wrapping */
uint32_t cycles_between(uint32_t start, uint32_t end); /* cycles from one reading to a later one */
uint32_t link_interrupt_cycles(void);            /* spent in the link's interrupt so far */
uint16_t random_seed(void);                      /* for the epoch at power-up */

/* motors.c (H-bridges and encoders) or motors_sim.c (the simulated arm) */
void motors_init(void);
void motors_read(int32_t counts[N_JOINTS]);
/* drive the voltages [V]; `on` false cuts the bridges (emergency stop, faults, off) */
void motors_drive(const float volts[N_JOINTS], bool on);
/* after the measured part of the tick: what the simulation does between two ticks */
void motors_between_ticks(void);

#endif
