/*
 * Reset vector table for the Cortex-M4 verification build (qemu-system-arm -M mps2-an386).
 *
 * The core reads the initial stack pointer and the reset handler from address 0. Reset jumps
 * to newlib's semihosting crt0 (_start, from rdimon.specs), which clears .bss, takes argc/argv
 * from the semihosting command line, calls main() and reports its exit code to the host.
 * qemu loads .data straight to its run address, so nothing is copied here.
 */
#include <stdint.h>

extern void _start(void);
extern uint32_t __stack_top;

/* Any fault stops the simulation through semihosting with a non-zero status. */
void pzc_fault_handler(void);
void pzc_fault_handler(void)
{
    /* SYS_EXIT (0x18) with ADP_Stopped_RunTimeErrorUnknown (0x20023). */
    __asm volatile("mov r0, #0x18\n\tldr r1, =0x20023\n\tbkpt 0xab" ::: "r0", "r1", "memory");
    for (;;) {
    }
}

typedef void (*pzc_vector_t)(void);

__attribute__((section(".vectors"), used)) static const pzc_vector_t pzc_vectors[16] = {
    (pzc_vector_t)(uintptr_t)&__stack_top, /* initial main stack pointer */
    _start,                                /* reset */
    pzc_fault_handler,                     /* NMI */
    pzc_fault_handler,                     /* HardFault */
    pzc_fault_handler,                     /* MemManage */
    pzc_fault_handler,                     /* BusFault */
    pzc_fault_handler,                     /* UsageFault */
    0, 0, 0, 0,                            /* reserved */
    pzc_fault_handler,                     /* SVCall */
    pzc_fault_handler,                     /* DebugMonitor */
    0,                                     /* reserved */
    pzc_fault_handler,                     /* PendSV */
    pzc_fault_handler,                     /* SysTick */
};
