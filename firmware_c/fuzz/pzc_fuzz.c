/*
 * libFuzzer harness: init, then one step per 16 input bytes (pos_code, force_code: 2 bytes
 * each; xd, vd, ad: 4 bytes each, little-endian), for both laws. Any undefined behaviour is
 * fatal (built with -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all). After
 * every step the DAC code must lie in [PZC_CODE_MIN, PZC_CODE_MAX] and every state word in
 * its declared range; otherwise the harness aborts and libFuzzer keeps the input.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "pzc_controller.h"
#include "pzc_params.h"

static int32_t le32(const uint8_t *p)
{
    const uint32_t u = (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
    return (u <= 0x7FFFFFFFu) ? (int32_t)u : (int32_t)(-(int32_t)(~u) - 1);
}

static void check(int ok)
{
    if (!ok) {
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    pzc_smc_state_t smc;
    pzc_pid_state_t pid;
    size_t k;
    uint32_t i;
    pzc_smc_init(&smc);
    pzc_pid_init(&pid);
    for (k = 0; k + 16u <= size; k += 16u) {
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
        check(pid.D >= PZC_WORD_MIN && pid.D <= PZC_WORD_MAX && pid.e_prev >= PZC_WORD_MIN && pid.e_prev <= PZC_WORD_MAX);
        for (i = 0u; i < PZC_N_PLAY; ++i) {
            check(smc.z[i] >= -PZC_PLAY_STATE_MAX && smc.z[i] <= PZC_PLAY_STATE_MAX);
            check(pid.z[i] >= -PZC_PLAY_STATE_MAX && pid.z[i] <= PZC_PLAY_STATE_MAX);
        }
    }
    return 0;
}
