/* The STM32F405 and Cortex-M4 registers the firmware uses (RM0090, PM0214), by address. */
#ifndef MANIP_REGS_H
#define MANIP_REGS_H

#include <stdint.h>

#define REG(address) (*(volatile uint32_t *)(address))

/* Cortex-M4 system control */
#define SCB_CPACR REG(0xE000ED88)
#define SCB_SHPR3 REG(0xE000ED20)
#define SYST_CSR REG(0xE000E010)
#define SYST_RVR REG(0xE000E014)
#define SYST_CVR REG(0xE000E018)
#define NVIC_ISER(n) REG(0xE000E100 + 4 * (n))
#define NVIC_IPR_BYTE(irq) (*(volatile uint8_t *)(0xE000E400 + (irq)))
#define DEMCR REG(0xE000EDFC)
#define DWT_CTRL REG(0xE0001000)
#define DWT_CYCCNT REG(0xE0001004)

/* reset and clock control */
#define RCC_BASE 0x40023800
#define RCC_CR REG(RCC_BASE + 0x00)
#define RCC_PLLCFGR REG(RCC_BASE + 0x04)
#define RCC_CFGR REG(RCC_BASE + 0x08)
#define RCC_AHB1ENR REG(RCC_BASE + 0x30)
#define RCC_AHB2ENR REG(RCC_BASE + 0x34)
#define RCC_APB1ENR REG(RCC_BASE + 0x40)
#define RCC_APB2ENR REG(RCC_BASE + 0x44)
#define FLASH_ACR REG(0x40023C00)

/* GPIO ports A..E, 0x400 apart */
#define GPIO_BASE(port) (0x40020000 + 0x400 * (port))
#define GPIO_MODER(port) REG(GPIO_BASE(port) + 0x00)
#define GPIO_OSPEEDR(port) REG(GPIO_BASE(port) + 0x08)
#define GPIO_PUPDR(port) REG(GPIO_BASE(port) + 0x0C)
#define GPIO_BSRR(port) REG(GPIO_BASE(port) + 0x18)
#define GPIO_AFR(port, half) REG(GPIO_BASE(port) + 0x20 + 4 * (half))

/* USART1 (the host link) and USART2 (the console) */
#define USART1_BASE 0x40011000
#define USART2_BASE 0x40004400
#define USART_SR(base) REG((base) + 0x00)
#define USART_DR(base) REG((base) + 0x04)
#define USART_BRR(base) REG((base) + 0x08)
#define USART_CR1(base) REG((base) + 0x0C)
#define USART_SR_RXNE (1u << 5)
#define USART_SR_TXE (1u << 7)
#define USART_SR_ORE (1u << 3)
#define USART_CR1_UE (1u << 13)
#define USART_CR1_TXEIE (1u << 7)
#define USART_CR1_RXNEIE (1u << 5)
#define USART_CR1_TE (1u << 3)
#define USART_CR1_RE (1u << 2)
#define USART1_IRQ 37

/* general-purpose and advanced timers */
#define TIM_CR1(base) REG((base) + 0x00)
#define TIM_SMCR(base) REG((base) + 0x08)
#define TIM_EGR(base) REG((base) + 0x14)
#define TIM_CCMR1(base) REG((base) + 0x18)
#define TIM_CCMR2(base) REG((base) + 0x1C)
#define TIM_CCER(base) REG((base) + 0x20)
#define TIM_CNT(base) REG((base) + 0x24)
#define TIM_PSC(base) REG((base) + 0x28)
#define TIM_ARR(base) REG((base) + 0x2C)
#define TIM_CCR(base, channel) REG((base) + 0x34 + 4 * ((channel) - 1))
#define TIM_BDTR(base) REG((base) + 0x44)
#define TIM2_BASE 0x40000000
#define TIM3_BASE 0x40000400
#define TIM4_BASE 0x40000800
#define TIM8_BASE 0x40010400

/* the true random number generator */
#define RNG_CR REG(0x50060800)
#define RNG_SR REG(0x50060804)
#define RNG_DR REG(0x50060808)

#endif
