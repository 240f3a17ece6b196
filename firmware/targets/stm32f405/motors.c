/* The arm's motors on the real target: three quadrature encoders (timer encoder mode) and
 * three H-bridges (PWM duty on TIM8, direction and a common enable on GPIO), pins.h. */
#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "pins.h"
#include "regs.h"

static const uint32_t ENCODER_TIMER[N_JOINTS] = {TIM2_BASE, TIM3_BASE, TIM4_BASE};
static const int ENCODER_SIGNS[N_JOINTS] = ENCODER_SIGN;
static const int PWM_SIGNS[N_JOINTS] = PWM_SIGN;
static const int DIRECTION[N_JOINTS] = DIRECTION_PINS;
static const uint32_t PWM_PERIOD = 168000000u / PWM_HZ; /* TIM8 counts at 168 MHz */
static uint16_t last_count[N_JOINTS];
static int32_t position[N_JOINTS]; /* 16-bit counters extended: counts since power-up */

static void pin_mode(int port, int pin, uint32_t mode, int function)
{
    GPIO_MODER(port) = (GPIO_MODER(port) & ~(3u << (2 * pin))) | (mode << (2 * pin));
    GPIO_OSPEEDR(port) |= 3u << (2 * pin);
    if (mode == 2u)
        GPIO_AFR(port, pin / 8) = (GPIO_AFR(port, pin / 8) & ~(0xFu << (4 * (pin % 8)))) | ((uint32_t)function << (4 * (pin % 8)));
}

static void encoder_init(uint32_t timer)
{
    TIM_SMCR(timer) = 3u;                  /* encoder mode 3: both edges of both channels */
    TIM_CCMR1(timer) = 1u | (1u << 8) | (3u << 4) | (3u << 12); /* TI1, TI2, a light input filter */
    TIM_CCER(timer) = 0;
    TIM_ARR(timer) = 0xFFFFFFFFu;          /* TIM3, TIM4 keep the low 16 bits */
    TIM_CNT(timer) = 0;
    TIM_CR1(timer) = 1u;
}

void motors_init(void)
{
    RCC_APB1ENR |= 0x7u;    /* TIM2, TIM3, TIM4 */
    RCC_APB2ENR |= 1u << 1; /* TIM8 */
    GPIO_BSRR(PORT_B) = 1u << (ENABLE_PIN + 16); /* bridges cut before anything else */
    pin_mode(PORT_B, ENABLE_PIN, 1u, 0);
    pin_mode(PORT_A, 0, 2u, 1);
    pin_mode(PORT_A, 1, 2u, 1);
    pin_mode(PORT_A, 6, 2u, 2);
    pin_mode(PORT_A, 7, 2u, 2);
    pin_mode(PORT_B, 6, 2u, 2);
    pin_mode(PORT_B, 7, 2u, 2);
    for (int j = 0; j < N_JOINTS; j++) {
        encoder_init(ENCODER_TIMER[j]);
        pin_mode(PORT_B, DIRECTION[j], 1u, 0);
    }
    pin_mode(PORT_C, 6, 2u, 3);
    pin_mode(PORT_C, 7, 2u, 3);
    pin_mode(PORT_C, 8, 2u, 3);
    TIM_PSC(TIM8_BASE) = 0;
    TIM_ARR(TIM8_BASE) = PWM_PERIOD - 1u;
    TIM_CCMR1(TIM8_BASE) = (6u << 4) | (1u << 3) | (6u << 12) | (1u << 11); /* PWM mode 1, preload */
    TIM_CCMR2(TIM8_BASE) = (6u << 4) | (1u << 3);
    TIM_CCER(TIM8_BASE) = 1u | (1u << 4) | (1u << 8);
    TIM_BDTR(TIM8_BASE) = 1u << 15; /* main output enable (an advanced timer) */
    TIM_EGR(TIM8_BASE) = 1u;
    TIM_CR1(TIM8_BASE) = 1u | (1u << 7);
}

void motors_read(int32_t counts[N_JOINTS])
{
    for (int j = 0; j < N_JOINTS; j++) {
        uint16_t now = (uint16_t)TIM_CNT(ENCODER_TIMER[j]);
        position[j] += (int16_t)(uint16_t)(now - last_count[j]); /* at most 38 counts a tick */
        last_count[j] = now;
        counts[j] = ENCODER_SIGNS[j] * position[j];
    }
}

void motors_drive(const float volts[N_JOINTS], bool on)
{
    for (int j = 0; j < N_JOINTS; j++) {
        float u = on ? volts[j] * (float)PWM_SIGNS[j] : 0.0f;
        float duty = (u < 0.0f ? -u : u) / SUPPLY_V;
        duty = duty > 1.0f ? 1.0f : duty;
        GPIO_BSRR(PORT_B) = u >= 0.0f ? 1u << DIRECTION[j] : 1u << (DIRECTION[j] + 16);
        TIM_CCR(TIM8_BASE, j + 1) = (uint32_t)(duty * (float)PWM_PERIOD);
    }
    GPIO_BSRR(PORT_B) = on ? 1u << ENABLE_PIN : 1u << (ENABLE_PIN + 16);
}

void motors_between_ticks(void) {}
