/*
 * Primitive check of pzc_fixed_armv7em.h on a Cortex-M4 (bare metal, qemu-system-arm -M
 * mps2-an386, output through semihosting).
 *
 * Built with -DPZC_FIXED_TARGET_HEADER="pzc_fixed_armv7em.h", so pzc_fixed.h's names are the
 * DSP replacements. Each one is compared with its rule written here in plain, portable 64-bit
 * arithmetic (not pzc_fixed.h's portable code), on every pair (and, for pzc_mlahr_s32, every
 * triple with a few accumulators) of extreme values and on pseudo-random inputs (xorshift64).
 * Under qemu this checks qemu's emulation of SMMLAR/SMMULR/QADD/QSUB as much as the header.
 * Prints one line per primitive and "mismatches: N"; exits 1 on any mismatch.
 */
#include <stdint.h>
#include <stdio.h>

#include "pzc_fixed.h"

#if !defined(PZC_TARGET_MULHR_S32) || !defined(PZC_TARGET_MLAHR_S32) || !defined(PZC_TARGET_ADD_SAT_S32) || \
    !defined(PZC_TARGET_SUB_SAT_S32)
#error "build with -DPZC_FIXED_TARGET_HEADER=\"pzc_fixed_armv7em.h\""
#endif

#define RANDOM_CASES 300000u
#define TWO32 INT64_C(0x100000000)

/* floor(x / d) for d > 0: C99 division truncates toward zero. */
static int64_t floor_div(int64_t x, int64_t d)
{
    return (x / d) - (((x % d) < 0) ? 1 : 0);
}

/* x modulo 2^32, as the int32 with the same low 32 bits. */
static int32_t wrap32(int64_t x)
{
    int64_t r = x - floor_div(x, TWO32) * TWO32; /* 0 <= r < 2^32 */
    if (r > (int64_t)INT32_MAX) {
        r -= TWO32;
    }
    return (int32_t)r;
}

static int32_t clamp32(int64_t x)
{
    return (int32_t)((x > INT32_MAX) ? INT32_MAX : ((x < INT32_MIN) ? INT32_MIN : x));
}

/* The rules: floor(a*b / 2^32 + 1/2) = floor((a*b + 2^31) / 2^32), with |a*b| <= 2^62. */
static int32_t ref_mulhr(int32_t a, int32_t b)
{
    return (int32_t)floor_div((int64_t)a * b + INT64_C(0x80000000), TWO32);
}

static int32_t ref_mlahr(int32_t acc, int32_t a, int32_t b)
{
    return wrap32((int64_t)acc + ref_mulhr(a, b));
}

static int32_t ref_add_sat(int32_t a, int32_t b)
{
    return clamp32((int64_t)a + b);
}

static int32_t ref_sub_sat(int32_t a, int32_t b)
{
    return clamp32((int64_t)a - b);
}

static uint32_t cases[5];
static uint32_t mismatches[5];
static const char *const names[5] = {"pzc_mulhr_s32", "pzc_mlahr_s32", "pzc_add_sat_s32", "pzc_sub_sat_s32", "(all)"};

static void compare(uint32_t i, int32_t got, int32_t want, int32_t acc, int32_t a, int32_t b)
{
    cases[i]++;
    if (got != want) {
        if (mismatches[i] < 5u) {
            printf("MISMATCH %s(acc=%ld, a=%ld, b=%ld): %ld, expected %ld\n", names[i], (long)acc, (long)a, (long)b,
                   (long)got, (long)want);
        }
        mismatches[i]++;
    }
}

static void check_pair(int32_t a, int32_t b)
{
    compare(0u, pzc_mulhr_s32(a, b), ref_mulhr(a, b), 0, a, b);
    compare(2u, pzc_add_sat_s32(a, b), ref_add_sat(a, b), 0, a, b);
    compare(3u, pzc_sub_sat_s32(a, b), ref_sub_sat(a, b), 0, a, b);
}

static uint64_t xorshift64(uint64_t *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    return *s;
}

/* A random int32: every bit pattern, or one shifted right by 0..31 (small magnitudes too). */
static int32_t random_s32(uint64_t *s)
{
    const uint64_t r = xorshift64(s);
    const int64_t wide = wrap32((int64_t)(r & UINT64_C(0xFFFFFFFF)));
    return ((r >> 63) != 0u) ? (int32_t)floor_div(wide, INT64_C(1) << ((r >> 32) & 31u)) : (int32_t)wide;
}

int main(void)
{
    /* INT32_MIN, INT32_MAX and, for k = 0..30, +-2^k, +-(2^k - 1), +-(2^31 - 2^k). */
    int32_t ext[1 + 6 * 31];
    uint32_t n = 0u;
    uint32_t k;
    ext[n++] = INT32_MIN;
    for (k = 0u; k < 31u; k++) {
        const int64_t p = INT64_C(1) << k;
        const int64_t v[6] = {p, -p, p - 1, -(p - 1), INT64_C(0x80000000) - p, p - INT64_C(0x80000000)};
        uint32_t j;
        for (j = 0u; j < 6u; j++) {
            ext[n++] = (int32_t)v[j];
        }
    }
    {
        static const int32_t accs[] = {0, 1, -1, INT32_MAX, INT32_MIN, 0x40000000, -0x40000000, 0x12345678};
        uint32_t i;
        uint32_t j;
        uint32_t m;
        for (i = 0u; i < n; i++) {
            for (j = 0u; j < n; j++) {
                check_pair(ext[i], ext[j]);
                for (m = 0u; m < sizeof accs / sizeof accs[0]; m++) {
                    compare(1u, pzc_mlahr_s32(accs[m], ext[i], ext[j]), ref_mlahr(accs[m], ext[i], ext[j]), accs[m], ext[i],
                            ext[j]);
                }
            }
        }
    }
    {
        uint64_t s = UINT64_C(0x9E3779B97F4A7C15);
        uint32_t r;
        for (r = 0u; r < RANDOM_CASES; r++) {
            const int32_t a = random_s32(&s);
            const int32_t b = random_s32(&s);
            const int32_t acc = random_s32(&s);
            check_pair(a, b);
            compare(1u, pzc_mlahr_s32(acc, a, b), ref_mlahr(acc, a, b), acc, a, b);
        }
    }
    for (k = 0u; k < 4u; k++) {
        printf("%s: %lu cases, %lu mismatches\n", names[k], (unsigned long)cases[k], (unsigned long)mismatches[k]);
        cases[4] += cases[k];
        mismatches[4] += mismatches[k];
    }
    printf("cases: %lu\nmismatches: %lu\n", (unsigned long)cases[4], (unsigned long)mismatches[4]);
    return (mismatches[4] == 0u) ? 0 : 1;
}
