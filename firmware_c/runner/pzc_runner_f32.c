/*
 * pzc_runner_f32: run the generated float32 controller over a vector file.
 *
 *   pzc_runner_f32 smc|pid IN.vec OUT.out
 *
 * IN.vec:  little-endian int32 words: N, then N records (pos_code, force_code, xd, vd, ad), the
 *          references as the bit patterns of float32 values in SI units (m, m/s, m/s^2).
 * OUT.out: little-endian int32 words: per step the DAC code, the number of state values W, then
 *          W words: first, then the bit patterns of the state's float32 values in the struct's
 *          order (docs/fixed-point.md, "float32 flavour"), the generated header's tables
 *          PZC_F32_SMC_STATE_WORDS and PZC_F32_PID_STATE_WORDS (the design's signal-flow table).
 * Byte order is assembled by hand and the bits are moved with memcpy, so the files mean the same
 * on every target.
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "pzc_controller_f32.h"

static int read_word(FILE *in, uint32_t *value)
{
    unsigned char b[4];
    if (fread(b, 1u, 4u, in) != 4u) {
        return 0;
    }
    *value = (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
    return 1;
}

static int write_word(FILE *out, uint32_t u)
{
    unsigned char b[4];
    b[0] = (unsigned char)(u & 0xFFu);
    b[1] = (unsigned char)((u >> 8) & 0xFFu);
    b[2] = (unsigned char)((u >> 16) & 0xFFu);
    b[3] = (unsigned char)((u >> 24) & 0xFFu);
    return fwrite(b, 1u, 4u, out) == 4u;
}

static float as_float(uint32_t bits)
{
    float f;
    memcpy(&f, &bits, sizeof f);
    return f;
}

static uint32_t float_bits(float f)
{
    uint32_t bits;
    memcpy(&bits, &f, sizeof bits);
    return bits;
}

static uint16_t as_code(uint32_t value)
{
    return (uint16_t)((value > 65535u) ? 65535u : value);
}

/* first, then the float values, as the model's values() lists them */
static void write_state(FILE *out, int32_t first, const float *values, uint32_t n)
{
    uint32_t i;
    write_word(out, n + 1u);
    write_word(out, (uint32_t)first);
    for (i = 0u; i < n; ++i) {
        write_word(out, float_bits(values[i]));
    }
}

int main(int argc, char **argv)
{
    FILE *in;
    FILE *out;
    uint32_t n = 0u;
    uint32_t rec[5];
    uint32_t k;
    uint32_t i;
    int is_smc;
    pzc_f32_smc_state_t smc;
    pzc_f32_pid_state_t pid;
    float values[((PZC_F32_SMC_N_WORDS > PZC_F32_PID_N_WORDS) ? PZC_F32_SMC_N_WORDS : PZC_F32_PID_N_WORDS) - 1u];

    if (argc != 4) {
        fprintf(stderr, "usage: %s smc|pid IN.vec OUT.out\n", argv[0]);
        return 2;
    }
    is_smc = (argv[1][0] == 's');
    in = fopen(argv[2], "rb");
    out = fopen(argv[3], "wb");
    if (in == NULL || out == NULL || !read_word(in, &n) || n > 0x7FFFFFFFu) {
        fprintf(stderr, "pzc_runner_f32: cannot open or read the files\n");
        return 2;
    }
    pzc_f32_smc_init(&smc);
    pzc_f32_pid_init(&pid);
    for (k = 0u; k < n; ++k) {
        uint16_t code;
        for (i = 0u; i < 5u; ++i) {
            if (!read_word(in, &rec[i])) {
                fprintf(stderr, "pzc_runner_f32: vector file ends early at step %lu\n", (unsigned long)k);
                return 2;
            }
        }
        if (is_smc) {
            code = pzc_f32_smc_step(&smc, as_code(rec[0]), as_code(rec[1]), as_float(rec[2]), as_float(rec[3]), as_float(rec[4]));
#define SMC_VALUE(index, member) values[(index) - 1u] = smc.member;
            PZC_F32_SMC_STATE_WORDS(SMC_VALUE)
#undef SMC_VALUE
            write_word(out, (uint32_t)code);
            write_state(out, smc.first, values, PZC_F32_SMC_N_WORDS - 1u);
        } else {
            code = pzc_f32_pid_step(&pid, as_code(rec[0]), as_code(rec[1]), as_float(rec[2]), as_float(rec[3]), as_float(rec[4]));
#define PID_VALUE(index, member) values[(index) - 1u] = pid.member;
            PZC_F32_PID_STATE_WORDS(PID_VALUE)
#undef PID_VALUE
            write_word(out, (uint32_t)code);
            write_state(out, pid.first, values, PZC_F32_PID_N_WORDS - 1u);
        }
    }
    fclose(in);
    return fclose(out) == 0 ? 0 : 1;
}
