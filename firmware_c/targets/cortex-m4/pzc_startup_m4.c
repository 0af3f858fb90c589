/*
 * Reset vector table for the Cortex-M4 verification build (qemu-system-arm -M mps2-an386).
 *
 * The core reads the initial stack pointer and the reset handler from address 0. Reset enables
 * the FPU (CP10 and CP11 full access in CPACR, then DSB and ISB, before any floating-point
 * instruction: the hard-float float32 build needs it, the soft-float builds do not mind), then
 * jumps to newlib's semihosting crt0 (_start, from rdimon.specs), which clears .bss, takes
 * argc/argv from the semihosting command line, calls main() and reports its exit code to the host.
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

/* CPACR (Coprocessor Access Control, System Control Block): CP10 and CP11 are bits 20-23. */
#define PZC_CPACR (*(volatile uint32_t *)0xE000ED88u)

void pzc_reset_handler(void);
void pzc_reset_handler(void)
{
    PZC_CPACR |= 0xFu << 20;
    __asm volatile("dsb\n\tisb" ::: "memory");
    _start();
}

typedef void (*pzc_vector_t)(void);

__attribute__((section(".vectors"), used)) static const pzc_vector_t pzc_vectors[16] = {
    (pzc_vector_t)(uintptr_t)&__stack_top, /* initial main stack pointer */
    pzc_reset_handler,                     /* reset */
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
