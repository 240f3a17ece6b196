/* Chip support of the STM32F405: the 168 MHz clock tree, USART1 (the host link) with
 * interrupt-driven ring buffers, USART2 (a console, transmit only), SysTick at the control
 * rate, the DWT cycle counter and the random number generator. Shared by the real and
 * the simulated-arm build; under QEMU (netduinoplus2) the clock tree, the DWT and the RNG
 * are not modelled, and the code says so where it matters. */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "hal.h"
#include "pins.h"
#include "regs.h"

#define CORE_HZ 168000000u
#define APB2_HZ 84000000u /* USART1 */
#define APB1_HZ 42000000u /* USART2 */
#define RX_SIZE 1024u     /* powers of two: the indices wrap by masking */
#define TX_SIZE 512u
#define CONSOLE_SIZE 256u

static uint8_t rx[RX_SIZE], tx[TX_SIZE], console[CONSOLE_SIZE];
static volatile uint32_t rx_head, rx_tail, tx_head, tx_tail, console_head, console_tail;
static volatile uint32_t rx_overruns;
static void (*tick_function)(void);
static bool cycle_counter_runs;

/* the simulator's loader leaves a random word here (the real chip uses its RNG) */
__attribute__((section(".seed"), used)) volatile uint32_t boot_seed;

static inline void interrupts_off(void) { __asm volatile("cpsid i" ::: "memory"); }
static inline void interrupts_on(void) { __asm volatile("cpsie i" ::: "memory"); }

#ifndef MANIP_SIMULATED_ARM
static bool wait_for(volatile uint32_t *reg, uint32_t mask, uint32_t tries)
{
    while (tries--)
        if (*reg & mask)
            return true;
    return false;
}
#endif

/* 8 MHz crystal -> PLL (M 8, N 336, P 2) -> 168 MHz; AHB 168, APB1 42, APB2 84 MHz; flash
 * 5 wait states with the prefetch and caches on. */
static uint32_t clock_init(void)
{
#ifdef MANIP_SIMULATED_ARM
    return CORE_HZ; /* QEMU's netduinoplus2 runs at 168 MHz and does not model the RCC */
#else
    RCC_CR |= 1u << 16; /* HSE on */
    if (!wait_for(&RCC_CR, 1u << 17, 1000000))
        return 16000000u; /* no crystal: stay on the 16 MHz HSI */
    FLASH_ACR = (1u << 8) | (1u << 9) | (1u << 10) | 5u;
    RCC_PLLCFGR = 8u | (336u << 6) | (0u << 16) | (1u << 22) | (7u << 24);
    RCC_CR |= 1u << 24; /* PLL on */
    if (!wait_for(&RCC_CR, 1u << 25, 1000000))
        return 16000000u;
    RCC_CFGR = (RCC_CFGR & ~0xFCF3u) | (5u << 10) | (4u << 13) | 2u; /* APB1 /4, APB2 /2, SW = PLL */
    wait_for(&RCC_CFGR, 2u << 2, 1000000);
    return CORE_HZ;
#endif
}

static void pin_alternate(int port, int pin, int function)
{
    GPIO_MODER(port) = (GPIO_MODER(port) & ~(3u << (2 * pin))) | (2u << (2 * pin));
    GPIO_OSPEEDR(port) |= 3u << (2 * pin);
    GPIO_AFR(port, pin / 8) = (GPIO_AFR(port, pin / 8) & ~(0xFu << (4 * (pin % 8)))) | ((uint32_t)function << (4 * (pin % 8)));
}

static uint32_t baud_divider(uint32_t bus_hz, uint32_t baud)
{
    return (bus_hz + baud / 2) / baud; /* 16x oversampling: mantissa and fraction in one */
}

uint32_t chip_init(void)
{
    uint32_t core_hz = clock_init();
    RCC_AHB1ENR |= 0x7u;               /* GPIO A, B, C */
    RCC_APB2ENR |= 1u << 4;            /* USART1 */
    RCC_APB1ENR |= 1u << 17;           /* USART2 */
    pin_alternate(PORT_A, 9, 7);
    pin_alternate(PORT_A, 10, 7);
    pin_alternate(PORT_A, 2, 7);
    USART_BRR(USART1_BASE) = baud_divider(APB2_HZ, LINK_BAUD);
    USART_CR1(USART1_BASE) = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
    USART_BRR(USART2_BASE) = baud_divider(APB1_HZ, CONSOLE_BAUD);
    USART_CR1(USART2_BASE) = USART_CR1_UE | USART_CR1_TE;
    NVIC_IPR_BYTE(USART1_IRQ) = 0x00; /* above the tick: bytes are taken while it runs */
    NVIC_ISER(USART1_IRQ / 32) = 1u << (USART1_IRQ % 32);
    DEMCR |= 1u << 24; /* trace on, for the DWT */
    DWT_CYCCNT = 0;
    DWT_CTRL |= 1u;
    uint32_t first = DWT_CYCCNT;
    for (volatile int i = 0; i < 100; i++) {
    }
    cycle_counter_runs = DWT_CYCCNT != first; /* QEMU has no DWT: SysTick's count then */
    return core_hz;
}

/* ------------------------------------------------------------------ the host link */

static volatile uint32_t interrupt_cycles;

uint32_t link_interrupt_cycles(void) { return interrupt_cycles; }

void USART1_IRQHandler(void)
{
    uint32_t start = cycles_now();
    uint32_t status = USART_SR(USART1_BASE);
    if (status & (USART_SR_RXNE | USART_SR_ORE)) {
        uint8_t byte = (uint8_t)USART_DR(USART1_BASE); /* reading DR clears RXNE and ORE */
        if (status & USART_SR_ORE)
            rx_overruns++;
        if (rx_head - rx_tail < RX_SIZE) {
            rx[rx_head % RX_SIZE] = byte;
            rx_head++;
        } else {
            rx_overruns++; /* the frame it belonged to fails its CRC and is counted */
        }
    }
    if ((status & USART_SR_TXE) && (USART_CR1(USART1_BASE) & USART_CR1_TXEIE)) {
        if (tx_tail == tx_head) {
            USART_CR1(USART1_BASE) &= ~USART_CR1_TXEIE;
        } else {
            USART_DR(USART1_BASE) = tx[tx_tail % TX_SIZE];
            tx_tail++;
        }
    }
    interrupt_cycles += cycles_between(start, cycles_now());
}

size_t link_span(size_t offset, const uint8_t **start)
{
    uint32_t unread = rx_head - rx_tail;
    if (offset >= unread)
        return 0;
    uint32_t at = (rx_tail + offset) % RX_SIZE;
    *start = rx + at;
    uint32_t to_end = RX_SIZE - at;
    return unread - offset < to_end ? unread - offset : to_end;
}

void link_consume(size_t count)
{
    rx_tail += count;
}

/* Moves what the data register takes now (all of it under QEMU, whose USART sends at once),
 * and leaves the rest to the TXE interrupt. */
static void transmit_kick(void)
{
    interrupts_off();
    while (tx_tail != tx_head && (USART_SR(USART1_BASE) & USART_SR_TXE)) {
        USART_DR(USART1_BASE) = tx[tx_tail % TX_SIZE];
        tx_tail++;
    }
    if (tx_tail != tx_head)
        USART_CR1(USART1_BASE) |= USART_CR1_TXEIE;
    interrupts_on();
}

bool link_send(const uint8_t *bytes, size_t length)
{
    if (length > TX_SIZE - (tx_head - tx_tail))
        return false; /* the host does not read: the reply is dropped, never waited for */
    for (size_t i = 0; i < length; i++)
        tx[(tx_head + i) % TX_SIZE] = bytes[i];
    tx_head += length;
    transmit_kick();
    return true;
}

/* ------------------------------------------------------------------ the console */

static void console_kick(void)
{
    while (console_tail != console_head && (USART_SR(USART2_BASE) & USART_SR_TXE)) {
        USART_DR(USART2_BASE) = console[console_tail % CONSOLE_SIZE];
        console_tail++;
    }
}

void console_write(const char *text)
{
    for (; *text && console_head - console_tail < CONSOLE_SIZE; text++) {
        console[console_head % CONSOLE_SIZE] = (uint8_t)*text;
        console_head++;
    }
    console_kick();
}

/* ------------------------------------------------------------------ time */

static uint32_t systick_reload;

void tick_start(uint32_t core_hz, void (*tick)(void))
{
    tick_function = tick;
    systick_reload = core_hz / CONTROL_RATE_HZ - 1u;
    SCB_SHPR3 = (SCB_SHPR3 & 0x00FFFFFFu) | (0x40u << 24); /* below the link's interrupt */
    SYST_RVR = systick_reload;
    SYST_CVR = 0;
    SYST_CSR = 0x7u; /* processor clock, interrupt, on */
}

void SysTick_Handler(void)
{
    /* QEMU's USART raises no TXE interrupt and takes one byte at a time: what is left is
     * sent from here, every tick (on the chip the interrupt has sent it already) */
    transmit_kick();
    console_kick();
    if (tick_function)
        tick_function();
    transmit_kick();
}

uint32_t cycles_now(void)
{
    if (cycle_counter_runs)
        return DWT_CYCCNT;
    /* SysTick counts down from its reload once per tick: cycles since the tick began
     * (under QEMU's -icount, instructions x 2^shift ns at 168 MHz) */
    return systick_reload - SYST_CVR;
}

uint32_t cycles_between(uint32_t start, uint32_t end)
{
    if (cycle_counter_runs || end >= start)
        return end - start;
    return end + systick_reload + 1u - start; /* SysTick's count went through a reload */
}

uint16_t random_seed(void)
{
#ifdef MANIP_SIMULATED_ARM
    return (uint16_t)(boot_seed ^ (boot_seed >> 16));
#else
    RCC_AHB2ENR |= 1u << 6; /* RNG clock: 48 MHz from the PLL's Q output */
    RNG_CR |= 1u << 2;
    if (wait_for(&RNG_SR, 1u, 100000))
        return (uint16_t)RNG_DR;
    return (uint16_t)(boot_seed ^ SYST_CVR); /* no RNG clock: what the RAM powered up with */
#endif
}
