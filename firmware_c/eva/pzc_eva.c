/*
 * Frama-C EVA entry point: one step of each law from any state inside the declared ranges,
 * with every input over its full range. EVA must prove the absence of runtime errors
 * (0 alarms), on x86_64 and on x86_16 (16-bit int).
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
    uint32_t i;
    const uint16_t pos = (uint16_t)in_range(0, 65535);
    const uint16_t force = (uint16_t)in_range(0, 65535);
    const int32_t xd = word(), vd = word(), ad = word();

    pzc_smc_init(&smc); /* binds the design's calibration block */
    pzc_pid_init(&pid);
    smc.first = in_range(0, 1);
    smc.x = word();
    smc.v = word();
    smc.d = word();
    smc.fe = word();
    smc.u_prev = word();
    smc.S = in_range(-PZC_SLIDING_MAX, PZC_SLIDING_MAX);
    smc.u = word();
    smc.xp = word();
    smc.vp = word();
    smc.dp = word();
    pid.first = in_range(0, 1);
    pid.e_prev = word();
    pid.D = word();
    pid.I = in_range(-PZC_INTEGRAL_MAX, PZC_INTEGRAL_MAX);
    pid.u = word();
    for (i = 0u; i < PZC_N_PLAY; ++i) {
        smc.z[i] = in_range(-PZC_PLAY_STATE_MAX, PZC_PLAY_STATE_MAX);
        pid.z[i] = in_range(-PZC_PLAY_STATE_MAX, PZC_PLAY_STATE_MAX);
    }
    (void)pzc_smc_step(&smc, pos, force, xd, vd, ad);
    (void)pzc_pid_step(&pid, pos, force, xd, vd, ad);
    return 0;
}
