/*
 * libFuzzer harness, for both laws. The first input byte chooses the start: bit 0 clear, init;
 * set, any state inside the declared ranges, taken from the next 4 * (10 + PZC_N_PLAY) bytes
 * (the same words seed both laws). Then one step per 16 input bytes (pos_code, force_code:
 * 2 bytes each; xd, vd, ad: 4 bytes each, little-endian). Any undefined behaviour is
 * fatal (built with -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all). After
 * every step the DAC code must lie in [PZC_CODE_MIN, PZC_CODE_MAX] and every state word in
 * its declared range; otherwise the harness aborts and libFuzzer keeps the input.
 *
 * The states are static, not on the stack: UBSan's pointer checks are comparisons, which
 * libFuzzer's comparison tracing records and feeds back into mutations, so a randomised stack
 * address would make two runs with the same -seed differ. With static states and a non-PIE
 * build (sim/verify.py) every address is fixed and -seed=N -runs=M repeats exactly.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "pzc_controller.h"
#include "pzc_params.h"

/* The storage word: pzc_params.h names it when it is narrower than 32 bits. */
#ifndef PZC_WORD_MIN
#define PZC_WORD_MIN INT32_MIN
#define PZC_WORD_MAX INT32_MAX
#endif

static int32_t le32(const uint8_t *p)
{
    const uint32_t u = (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
    return (u <= 0x7FFFFFFFu) ? (int32_t)u : (int32_t)(-(int32_t)(~u) - 1);
}

/* A 32-bit input word mapped onto [lo, hi] (lo <= hi), without overflow. */
static int32_t in_range(const uint8_t *p, int64_t lo, int64_t hi)
{
    const uint64_t span = (uint64_t)(hi - lo) + 1u;
    return (int32_t)(lo + (int64_t)((uint64_t)(uint32_t)le32(p) % span));
}

static size_t declared_state(const uint8_t *p, pzc_smc_state_t *smc, pzc_pid_state_t *pid)
{
    uint32_t i;
    smc->first = 0;
    smc->x = in_range(p, PZC_WORD_MIN, PZC_WORD_MAX);
    smc->v = in_range(p + 4, PZC_WORD_MIN, PZC_WORD_MAX);
    smc->d = in_range(p + 8, PZC_WORD_MIN, PZC_WORD_MAX);
    smc->fe = in_range(p + 12, PZC_WORD_MIN, PZC_WORD_MAX);
    smc->u_prev = in_range(p + 16, PZC_WORD_MIN, PZC_WORD_MAX);
    smc->S = in_range(p + 20, -PZC_SLIDING_MAX, PZC_SLIDING_MAX);
    smc->u = in_range(p + 24, PZC_WORD_MIN, PZC_WORD_MAX);
    smc->xp = in_range(p + 28, PZC_WORD_MIN, PZC_WORD_MAX);
    smc->vp = in_range(p + 32, PZC_WORD_MIN, PZC_WORD_MAX);
    smc->dp = in_range(p + 36, PZC_WORD_MIN, PZC_WORD_MAX);
    pid->first = 0;
    pid->e_prev = smc->x;
    pid->D = smc->v;
    pid->I = in_range(p + 20, -PZC_INTEGRAL_MAX, PZC_INTEGRAL_MAX);
    pid->u = smc->u;
    for (i = 0u; i < PZC_N_PLAY; ++i) {
        smc->z[i] = in_range(p + 40u + 4u * i, -PZC_PLAY_STATE_MAX, PZC_PLAY_STATE_MAX);
        pid->z[i] = smc->z[i];
    }
    return 40u + 4u * PZC_N_PLAY;
}

static void check(int ok)
{
    if (!ok) {
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static pzc_smc_state_t smc;
    static pzc_pid_state_t pid;
    size_t k;
    uint32_t i;
    pzc_smc_init(&smc);
    pzc_pid_init(&pid);
    if (size == 0u) {
        return 0;
    }
    k = 1u;
    if ((data[0] & 1u) != 0u && size >= 1u + 40u + 4u * PZC_N_PLAY) {
        k += declared_state(data + 1, &smc, &pid);
    }
    for (; k + 16u <= size; k += 16u) {
        const uint16_t pos = (uint16_t)(data[k] | (data[k + 1] << 8));
        const uint16_t force = (uint16_t)(data[k + 2] | (data[k + 3] << 8));
        const int32_t xd = le32(data + k + 4), vd = le32(data + k + 8), ad = le32(data + k + 12);
        const uint16_t c1 = pzc_smc_step(&smc, pos, force, xd, vd, ad);
        const uint16_t c2 = pzc_pid_step(&pid, pos, force, xd, vd, ad);
        check(c1 >= PZC_CODE_MIN && c1 <= PZC_CODE_MAX && c2 >= PZC_CODE_MIN && c2 <= PZC_CODE_MAX);
        check(smc.first == 0 && pid.first == 0);
        check(smc.S >= -PZC_SLIDING_MAX && smc.S <= PZC_SLIDING_MAX);
        check(pid.I >= -PZC_INTEGRAL_MAX && pid.I <= PZC_INTEGRAL_MAX);
        check(smc.x >= PZC_WORD_MIN && smc.x <= PZC_WORD_MAX && smc.v >= PZC_WORD_MIN && smc.v <= PZC_WORD_MAX);
        check(smc.d >= PZC_WORD_MIN && smc.d <= PZC_WORD_MAX && smc.fe >= PZC_WORD_MIN && smc.fe <= PZC_WORD_MAX);
        check(smc.xp >= PZC_WORD_MIN && smc.xp <= PZC_WORD_MAX && smc.vp >= PZC_WORD_MIN && smc.vp <= PZC_WORD_MAX);
        check(smc.dp >= PZC_WORD_MIN && smc.dp <= PZC_WORD_MAX && smc.u_prev >= PZC_WORD_MIN && smc.u_prev <= PZC_WORD_MAX);
        check(pid.D >= PZC_WORD_MIN && pid.D <= PZC_WORD_MAX && pid.e_prev >= PZC_WORD_MIN && pid.e_prev <= PZC_WORD_MAX);
        for (i = 0u; i < PZC_N_PLAY; ++i) {
            check(smc.z[i] >= -PZC_PLAY_STATE_MAX && smc.z[i] <= PZC_PLAY_STATE_MAX);
            check(pid.z[i] >= -PZC_PLAY_STATE_MAX && pid.z[i] <= PZC_PLAY_STATE_MAX);
        }
    }
    return 0;
}
