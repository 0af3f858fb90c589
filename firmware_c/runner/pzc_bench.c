/*
 * pzc_bench: N steps of the generated controller on a synthetic triangle-wave input, for
 * instruction counting under callgrind (--toggle-collect=<step function>).
 *
 *   pzc_bench smc|pid fixed|double|float N
 *
 * The inputs sweep the position code between 1/4 and 3/4 of full scale (a triangle, integer
 * arithmetic only) with the reference following it, so the step runs its ordinary paths.
 *
 * Built with -DPZC_BENCH_FIXED_ONLY it needs only the fixed flavour (pzc_controller.c), as the
 * frozen firmware_c/baseline/ has no double flavour; "double" is then refused. Built with
 * -DPZC_BENCH_F32 it also runs the float32 flavour (pzc_controller_f32.c), as "float".
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "pzc_controller.h"
#ifndef PZC_BENCH_FIXED_ONLY
#include "pzc_controller_f64.h"
#endif
#ifdef PZC_BENCH_F32
#include "pzc_controller_f32.h"
#endif

int main(int argc, char **argv)
{
    pzc_smc_state_t smc;
    pzc_pid_state_t pid;
#ifndef PZC_BENCH_FIXED_ONLY
    pzc_f64_smc_state_t smc_f;
    pzc_f64_pid_state_t pid_f;
#endif
#ifdef PZC_BENCH_F32
    pzc_f32_smc_state_t smc_s;
    pzc_f32_pid_state_t pid_s;
    const int is_float = (argc == 4) && (argv[2][0] == 'f') && (argv[2][1] == 'l');
#endif
    long n;
    long k;
    uint32_t sink = 0u;
    int is_smc;
    int is_fixed;

    if (argc != 4) {
        fprintf(stderr, "usage: %s smc|pid fixed|double|float N\n", argv[0]);
        return 2;
    }
    is_smc = (argv[1][0] == 's');
    is_fixed = (argv[2][0] == 'f') && (argv[2][1] == 'i');
    n = strtol(argv[3], NULL, 10);
    pzc_smc_init(&smc);
    pzc_pid_init(&pid);
#ifdef PZC_BENCH_FIXED_ONLY
    if (!is_fixed) {
        fprintf(stderr, "%s: built with PZC_BENCH_FIXED_ONLY, no double flavour\n", argv[0]);
        return 2;
    }
#else
    pzc_f64_smc_init(&smc_f);
    pzc_f64_pid_init(&pid_f);
#endif
#ifdef PZC_BENCH_F32
    pzc_f32_smc_init(&smc_s);
    pzc_f32_pid_init(&pid_s);
#endif
    for (k = 0; k < n; ++k) {
        const long phase = k % 20000L;
        const long tri = (phase < 10000L) ? phase : (20000L - phase);      /* 0 .. 10000 */
        const uint16_t pos = (uint16_t)(16384L + (tri * 32768L) / 10000L); /* 1/4 .. 3/4 */
        const uint16_t force = (uint16_t)(13107L + (k % 7L));
#ifndef PZC_BENCH_FIXED_ONLY
        const double xd = 2e-6 + 1.6e-9 * (double)tri;                     /* 2 .. 18 um */
#endif
        const int32_t xd_q = (int32_t)((double)tri * 7036.0) + 8796093;    /* about the same */
#ifdef PZC_BENCH_F32
        const float xd_s = 2e-6f + 1.6e-9f * (float)tri;
        if (is_float) {
            sink += is_smc ? pzc_f32_smc_step(&smc_s, pos, force, xd_s, 0.0f, 0.0f)
                           : pzc_f32_pid_step(&pid_s, pos, force, xd_s, 0.0f, 0.0f);
            continue;
        }
#endif
        if (is_fixed) {
            sink += is_smc ? pzc_smc_step(&smc, pos, force, xd_q, 0, 0) : pzc_pid_step(&pid, pos, force, xd_q, 0, 0);
        } else {
#ifndef PZC_BENCH_FIXED_ONLY
            sink += is_smc ? pzc_f64_smc_step(&smc_f, pos, force, xd, 0.0, 0.0)
                           : pzc_f64_pid_step(&pid_f, pos, force, xd, 0.0, 0.0);
#endif
        }
    }
#ifdef PZC_BENCH_FIXED_ONLY
    printf("%lu %lu 0\n", (unsigned long)sink, (unsigned long)sizeof(pzc_smc_state_t));
#else
    printf("%lu %lu %lu\n", (unsigned long)sink, (unsigned long)sizeof(pzc_smc_state_t), (unsigned long)sizeof(pzc_f64_smc_state_t));
#endif
    return 0;
}
