/*
 * pzc_runner_avr: the vector runner for the 8-bit AVR (atmega328p, int is 16 bits), run under
 * simavr. There is no file system, so the input records are compiled in (pzc_vectors_avr.h,
 * written by sim/verification/verify.py into flash, with the state words to start from when the stretch
 * does not start at init) and the outputs go out on USART0, one line per step:
 * the DAC code, the number of state words W, then the W state words, each as 8 hex digits of
 * its 32-bit two's complement. After the last step the core sleeps with interrupts off, which
 * ends the simulation.
 */
#include <stdint.h>

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>

#include "pzc_controller.h"
#include "pzc_vectors_avr.h" /* PZC_AVR_STEPS, pzc_avr_records[PZC_AVR_STEPS][5] in PROGMEM */

#define MAX_WORDS 64u

static void uart_put(char c)
{
    while ((UCSR0A & (1u << UDRE0)) == 0u) {
    }
    UDR0 = (uint8_t)c;
}

static void uart_put_hex(int32_t value)
{
    static const char digits[] = "0123456789abcdef";
    const uint32_t u = (uint32_t)value;
    uint8_t shift = 32u;
    while (shift > 0u) {
        shift = (uint8_t)(shift - 4u);
        uart_put(digits[(u >> shift) & 0xFu]);
    }
}

static uint16_t as_code(int32_t value)
{
    return (uint16_t)((value < 0) ? 0 : ((value > 65535L) ? 65535L : value));
}

int main(void)
{
    static pzc_smc_state_t smc;
    static int32_t words[MAX_WORDS];
    uint16_t k;
    uint32_t i;
    uint32_t count;

    UCSR0A = (uint8_t)(1u << U2X0); /* fastest rate the simulated USART allows */
    UBRR0 = 0u;
    UCSR0B = (uint8_t)(1u << TXEN0);
    pzc_smc_init(&smc);
#ifdef PZC_AVR_START_WORDS
    /* the state before the stretch, in pzc_smc_export_words() order */
    /* (the generated header's table of the words, PZC_SMC_STATE_WORDS: index, member, range) */
    smc.first = (int32_t)pgm_read_dword(&pzc_avr_start[0]);
#define START_WORD(index, member, lo, hi) smc.member = (int32_t)pgm_read_dword(&pzc_avr_start[(index)]);
    PZC_SMC_STATE_WORDS(START_WORD)
#undef START_WORD
#endif
    for (k = 0u; k < PZC_AVR_STEPS; ++k) {
        int32_t rec[5];
        uint16_t code;
        for (i = 0u; i < 5u; ++i) {
            rec[i] = (int32_t)pgm_read_dword(&pzc_avr_records[k][i]);
        }
        code = pzc_smc_step(&smc, as_code(rec[0]), as_code(rec[1]), rec[2], rec[3], rec[4]);
        count = pzc_smc_export_words(&smc, words, MAX_WORDS);
        uart_put_hex((int32_t)code);
        uart_put(' ');
        uart_put_hex((int32_t)count);
        for (i = 0u; (i < count) && (i < MAX_WORDS); ++i) {
            uart_put(' ');
            uart_put_hex(words[i]);
        }
        uart_put('\n');
    }
    uart_put('E');
    uart_put('N');
    uart_put('D');
    uart_put('\n');
    while ((UCSR0A & (1u << TXC0)) == 0u) {
    }
    cli();
    SMCR = (uint8_t)((1u << SM1) | (1u << SE)); /* power-down, sleep enabled */
    sleep_cpu();
    return 0;
}
