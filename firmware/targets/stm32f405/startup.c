/* Reset and the vector table of the STM32F405: copy .data, zero .bss, turn the FPU on
 * (before the first floating-point instruction: a NOCP UsageFault otherwise), call main. */
#include <stdint.h>

#include "regs.h"

extern uint32_t _data_load, _data_start, _data_end, _bss_start, _bss_end, _stack_top;
int main(void);
void reset_handler(void);
void SysTick_Handler(void);
void USART1_IRQHandler(void);

static void fault_handler(void)
{
    /* nothing sane is left to do: the drives' enable line is low after reset, and a
     * watchdog-less fault stops here with the bridges off (motors_init never ran again) */
    for (;;) {
    }
}

static void default_handler(void)
{
    for (;;) {
    }
}

__attribute__((section(".vectors"), used)) static void (*const vectors[16 + 82])(void) = {
    [0] = (void (*)(void))(&_stack_top),
    [1] = reset_handler,
    [2] = default_handler, /* NMI */
    [3] = fault_handler,   /* HardFault */
    [4] = fault_handler,   /* MemManage */
    [5] = fault_handler,   /* BusFault */
    [6] = fault_handler,   /* UsageFault */
    [11] = default_handler, /* SVCall */
    [14] = default_handler, /* PendSV */
    [15] = SysTick_Handler,
    [16 + USART1_IRQ] = USART1_IRQHandler,
};

void reset_handler(void)
{
    uint32_t *from = &_data_load;
    for (uint32_t *to = &_data_start; to < &_data_end;)
        *to++ = *from++;
    for (uint32_t *to = &_bss_start; to < &_bss_end;)
        *to++ = 0;
    SCB_CPACR |= 0xFu << 20; /* CP10 and CP11: full access */
    __asm volatile("dsb\n\tisb" ::: "memory");
    main();
    for (;;) {
    }
}
