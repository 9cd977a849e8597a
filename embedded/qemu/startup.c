/* Reset and fault handlers and the vector table for a Cortex-M4F: copies
 * .data, clears .bss, turns the FPU on (CP10/CP11 full access) and calls
 * main(). A fault ends the emulation with a message and a failure. */
#include <stdint.h>

#include "semihost.h"

extern uint32_t __data_start, __data_end, __data_load, __bss_start, __bss_end, __stack_top;
int main(void);

__attribute__((noreturn)) void reset_handler(void) {
    uint32_t *src = &__data_load, *dst = &__data_start;
    volatile uint32_t *cpacr = (volatile uint32_t *)0xE000ED88u;
    while (dst < &__data_end) *dst++ = *src++;
    for (dst = &__bss_start; dst < &__bss_end;) *dst++ = 0;
    *cpacr |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    sh_exit(main() == 0);
}

__attribute__((noreturn)) static void fault_handler(void) {
    static const char msg[] = "firmware: a processor fault (HardFault, MemManage, BusFault or UsageFault)\n";
    int fd = sh_open(":tt", 8);
    sh_write(fd, msg, sizeof msg - 1);
    sh_exit(0);
}

__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&__stack_top),
    reset_handler,
    fault_handler, /* NMI */
    fault_handler, /* HardFault */
    fault_handler, /* MemManage */
    fault_handler, /* BusFault */
    fault_handler, /* UsageFault */
    0, 0, 0, 0,
    fault_handler, /* SVCall */
    fault_handler, /* DebugMonitor */
    0,
    fault_handler, /* PendSV */
    fault_handler, /* SysTick */
};
