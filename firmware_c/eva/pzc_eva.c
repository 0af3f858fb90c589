/*
 * Frama-C EVA entry point: one step of each law from any state inside the declared ranges,
 * with every input over its full range. EVA must prove the absence of runtime errors
 * (0 alarms), on x86_64 and on x86_16 (16-bit int). The state words and their declared ranges
 * are the generated header's tables (PZC_SMC_STATE_WORDS, PZC_PID_STATE_WORDS: the design's
 * signal-flow table), so a word a block adds is covered with no change here.
 */
#include <stdint.h>

#include "__fc_builtin.h"
#include "pzc_controller.h"
#include "pzc_params.h"

/* The storage word: pzc_params.h names it when it is narrower than 32 bits. */
#ifndef PZC_WORD_MIN
#define PZC_WORD_MIN INT32_MIN
#define PZC_WORD_MAX INT32_MAX
#endif

/* long long intervals: the same on x86_64 and on x86_16, where int has 16 bits */
static int32_t in_range(long long lo, long long hi) { return (int32_t)Frama_C_long_long_interval(lo, hi); }
static int32_t word(void) { return in_range(PZC_WORD_MIN, PZC_WORD_MAX); }

int main(void)
{
    pzc_smc_state_t smc;
    pzc_pid_state_t pid;
    const uint16_t pos = (uint16_t)in_range(0, 65535);
    const uint16_t force = (uint16_t)in_range(0, 65535);
    const int32_t xd = word(), vd = word(), ad = word();

    pzc_smc_init(&smc); /* binds the design's calibration block */
    pzc_pid_init(&pid);
    smc.first = in_range(0, 1);
    pid.first = in_range(0, 1);
#define ANY_SMC(index, member, lo, hi) smc.member = in_range((lo), (hi));
#define ANY_PID(index, member, lo, hi) pid.member = in_range((lo), (hi));
    PZC_SMC_STATE_WORDS(ANY_SMC)
    PZC_PID_STATE_WORDS(ANY_PID)
#undef ANY_SMC
#undef ANY_PID
    (void)pzc_smc_step(&smc, pos, force, xd, vd, ad);
    (void)pzc_pid_step(&pid, pos, force, xd, vd, ad);
    return 0;
}
