/*
 * pzc_runner: run the generated fixed-point controller over a vector file.
 *
 *   pzc_runner smc|pid IN.vec OUT.out
 *
 * IN.vec:  little-endian int32 words: N, then N records of (pos_code, force_code, xd, vd, ad).
 * OUT.out: little-endian int32 words: per step the DAC code, the number of state words W, then
 *          the W state words after the step (docs/fixed-point.md order).
 * Byte order is assembled by hand, so the files mean the same on big-endian targets.
 */
#include <stdint.h>
#include <stdio.h>

#include "pzc_controller.h"

#define MAX_WORDS 256u

static int read_word(FILE *in, int32_t *value)
{
    unsigned char b[4];
    uint32_t u;
    if (fread(b, 1u, 4u, in) != 4u) {
        return 0;
    }
    u = (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
    /* two's complement to signed without an implementation-defined conversion */
    *value = (u <= 0x7FFFFFFFu) ? (int32_t)u : (int32_t)(-(int32_t)(~u) - 1);
    return 1;
}

static int write_word(FILE *out, int32_t value)
{
    unsigned char b[4];
    const uint32_t u = (uint32_t)value;
    b[0] = (unsigned char)(u & 0xFFu);
    b[1] = (unsigned char)((u >> 8) & 0xFFu);
    b[2] = (unsigned char)((u >> 16) & 0xFFu);
    b[3] = (unsigned char)((u >> 24) & 0xFFu);
    return fwrite(b, 1u, 4u, out) == 4u;
}

static uint16_t as_code(int32_t value)
{
    return (uint16_t)((value < 0) ? 0 : ((value > 65535) ? 65535 : value));
}

int main(int argc, char **argv)
{
    FILE *in;
    FILE *out;
    int32_t n = 0;
    int32_t rec[5];
    int32_t words[MAX_WORDS];
    int32_t k;
    uint32_t i;
    uint32_t count;
    int is_smc;
    pzc_smc_state_t smc;
    pzc_pid_state_t pid;

    if (argc != 4) {
        fprintf(stderr, "usage: %s smc|pid IN.vec OUT.out\n", argv[0]);
        return 2;
    }
    is_smc = (argv[1][0] == 's');
    in = fopen(argv[2], "rb");
    out = fopen(argv[3], "wb");
    if (in == NULL || out == NULL || !read_word(in, &n) || n < 0) {
        fprintf(stderr, "pzc_runner: cannot open or read the files\n");
        return 2;
    }
    pzc_smc_init(&smc);
    pzc_pid_init(&pid);
    for (k = 0; k < n; ++k) {
        uint16_t code;
        for (i = 0u; i < 5u; ++i) {
            if (!read_word(in, &rec[i])) {
                fprintf(stderr, "pzc_runner: vector file ends early at step %ld\n", (long)k);
                return 2;
            }
        }
        if (is_smc) {
            code = pzc_smc_step(&smc, as_code(rec[0]), as_code(rec[1]), rec[2], rec[3], rec[4]);
            count = pzc_smc_export_words(&smc, words, MAX_WORDS);
        } else {
            code = pzc_pid_step(&pid, as_code(rec[0]), as_code(rec[1]), rec[2], rec[3], rec[4]);
            count = pzc_pid_export_words(&pid, words, MAX_WORDS);
        }
        write_word(out, (int32_t)code);
        write_word(out, (int32_t)count);
        for (i = 0u; i < count; ++i) {
            write_word(out, words[i]);
        }
    }
    fclose(in);
    return fclose(out) == 0 ? 0 : 1;
}
