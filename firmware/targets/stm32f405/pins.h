/* The pin map of the real target: which pin goes to which encoder and H-bridge
 * (docs/firmware.md has the wiring table). Ports: 0 = A, 1 = B, 2 = C. */
#ifndef MANIP_PINS_H
#define MANIP_PINS_H

#define PORT_A 0
#define PORT_B 1
#define PORT_C 2

#include "manip_protocol.h"

/* host link: USART1, PA9 TX / PA10 RX (AF7), LINK_BAUD 8N1 (manip_protocol.h: 1 Mbaud, exact
 * from the 84 MHz APB2); console: USART2 TX on PA2 */
#define CONSOLE_BAUD 115200u

/* quadrature encoders (timer encoder mode, x4): column TIM2 on PA0/PA1 (AF1, 32 bit),
 * shoulder TIM3 on PA6/PA7 (AF2), elbow TIM4 on PB6/PB7 (AF2), both 16 bit, extended in
 * software. ENCODER_SIGN flips a joint whose counts run against its positive direction. */
#define ENCODER_SIGN {1, 1, 1}

/* H-bridges: PWM on TIM8 CH1..CH3 = PC6, PC7, PC8 (AF3) at 20 kHz; direction on PB12, PB13,
 * PB14 (high: positive voltage); the bridges' common enable on PB15 (low: drives cut).
 * PWM_SIGN flips a joint whose motor turns against its positive direction. */
#define PWM_HZ 20000u
#define DIRECTION_PINS {12, 13, 14}
#define ENABLE_PIN 15
#define PWM_SIGN {1, 1, 1}

#endif
