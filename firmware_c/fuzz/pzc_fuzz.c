/*
 * libFuzzer harness, for both laws. The first input byte chooses the start: bit 0 clear, init;
 * set, any state inside the declared ranges, taken from the next STATE_BYTES bytes (4 per state
 * word after `first`; word i of each law from bytes 4 (i - 1) on, so the same bytes seed both
 * laws). Then one step per 16 input bytes (pos_code, force_code: 2 bytes each; xd, vd, ad: 4
 * bytes each, little-endian). Any undefined behaviour is fatal (built with
 * -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all). After every step the DAC
 * code must lie in [PZC_CODE_MIN, PZC_CODE_MAX] and every state word in its declared range;
 * otherwise the harness aborts and libFuzzer keeps the input. The words and their ranges are
 * the generated header's tables (PZC_SMC_STATE_WORDS, PZC_PID_STATE_WORDS: the design's
 * signal-flow table), so a word a block adds is drawn and checked with no change here.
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

/* Bytes of a declared start: 4 per state word after `first`, for the law with more words. */
#define STATE_WORDS_MAX ((PZC_SMC_N_WORDS > PZC_PID_N_WORDS) ? PZC_SMC_N_WORDS : PZC_PID_N_WORDS)
#define STATE_BYTES (4u * (STATE_WORDS_MAX - 1u))

static size_t declared_state(const uint8_t *p, pzc_smc_state_t *smc, pzc_pid_state_t *pid)
{
    smc->first = 0;
    pid->first = 0;
#define DRAW_SMC(index, member, lo, hi) smc->member = in_range(p + 4u * ((index) - 1u), (lo), (hi));
#define DRAW_PID(index, member, lo, hi) pid->member = in_range(p + 4u * ((index) - 1u), (lo), (hi));
    PZC_SMC_STATE_WORDS(DRAW_SMC)
    PZC_PID_STATE_WORDS(DRAW_PID)
#undef DRAW_SMC
#undef DRAW_PID
    return STATE_BYTES;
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
    pzc_smc_init(&smc);
    pzc_pid_init(&pid);
    if (size == 0u) {
        return 0;
    }
    k = 1u;
    if ((data[0] & 1u) != 0u && size >= 1u + STATE_BYTES) {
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
#define IN_SMC(index, member, lo, hi) check(smc.member >= (lo) && smc.member <= (hi));
#define IN_PID(index, member, lo, hi) check(pid.member >= (lo) && pid.member <= (hi));
        PZC_SMC_STATE_WORDS(IN_SMC)
        PZC_PID_STATE_WORDS(IN_PID)
#undef IN_SMC
#undef IN_PID
    }
    return 0;
}
