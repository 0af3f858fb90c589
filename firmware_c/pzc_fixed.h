/**
 * @file pzc_fixed.h
 * @brief Fixed-point runtime of the piezo-stage controller firmware (C99, header only).
 *
 * Every function is defined for EVERY input value (one exception: pzc_term_u64() takes shift
 * counts 0..62 only, see its group): no signed overflow, no right shift of a negative value, no
 * shift by the operand's width or more, no conversion of an out-of-range value to a signed type.
 * Only fixed-width types are used in arithmetic, so the results are the same bits where `int`
 * is 16 bits (AVR, some DSPs) as on a 64-bit host.
 *
 * THE rounding rule (every right shift that drops bits and rounds):
 *     round half up:  y = floor(x / 2^n + 1/2)   (ties go toward +infinity)
 *
 * THE saturation rule (every narrowing):
 *     clamp to the destination type's range:  y = min(max(x, TYPE_MIN), TYPE_MAX)
 *
 * A narrowing to storage (int64 intermediate -> int32/int16/uint16) first rounds with the
 * rounding rule, then saturates with the saturation rule: one rounding, one saturation.
 *
 * Portable arithmetic shift: C99 leaves `x >> n` implementation-defined for negative x, so
 * pzc_asr_s64() computes floor(x / 2^n) from shifts of non-negative values only, using
 * floor(x / 2^n) = -floor((-x - 1) / 2^n) - 1 for x < 0 (and -x - 1 cannot overflow).
 *
 * Naming: `pzc_<operation>_<type>`, type s16/u16/s32/s64 = int16_t/uint16_t/int32_t/int64_t;
 * shift counts are uint32_t.
 *
 * The helpers are grouped by family (Doxygen groups, all in @ref pzc_fixed); each group states
 * its scaling and overflow behaviour.
 */
#ifndef PZC_FIXED_H
#define PZC_FIXED_H

#include <stdint.h>

/* A target header may replace any primitive below with the target's own instructions: it
   defines the function and PZC_TARGET_<NAME> (e.g. PZC_TARGET_MLAHR_S32 for pzc_mlahr_s32),
   and is named at compile time, e.g. -DPZC_FIXED_TARGET_HEADER='"pzc_fixed_armv7em.h"'. Every
   replacement must give the same bits as the portable definition, for every input. */
#ifdef PZC_FIXED_TARGET_HEADER
#include PZC_FIXED_TARGET_HEADER
#endif

/**
 * @defgroup pzc_fixed Fixed-point runtime
 * @brief The helpers the generated step calls, by family.
 *
 * @par Q formats
 * A Qm.n value is an integer q standing for q * 2^-n (n fractional bits, m integer bits, sign
 * not counted). No helper knows a format: the caller keeps track of n, and the notes below say
 * how each family moves it (unchanged, shifted by the shift count, or added in a product).
 */

/**
 * @brief INT64_MIN spelled with signed constants only (cppcheck's MISRA addon reads
 * `<stdint.h>`'s INT64_MIN as needing an unsigned suffix, rule 7.2).
 * @ingroup pzc_fixed
 */
#define PZC_S64_MIN (-INT64_C(0x7FFFFFFFFFFFFFFF) - INT64_C(1))

/**
 * @defgroup pzc_fixed_sat Saturation (the one saturation rule)
 * @ingroup pzc_fixed
 * @brief Narrow an int64 to int32, int16 or uint16 by clamping to the destination's range.
 *
 * @par Scaling and overflow behaviour
 * The Q format is unchanged: only the range narrows. A value that fits is returned exactly; any
 * other becomes the nearer end of the range (never wraps). Nothing rounds: a narrowing that
 * also drops fractional bits rounds first (@ref pzc_fixed_shift), then saturates here.
 * @{
 */

#ifndef PZC_TARGET_SAT_S32
/** @brief Saturate to int32: min(max(x, INT32_MIN), INT32_MAX). */
static inline int32_t pzc_sat_s32(int64_t x)
{
    int32_t y;
    if (x > (int64_t)INT32_MAX) {
        y = INT32_MAX;
    } else if (x < (int64_t)INT32_MIN) {
        y = (int32_t)INT32_MIN;
    } else {
        y = (int32_t)x; /* in range: the conversion is exact */
    }
    return y;
}
#endif

#ifndef PZC_TARGET_SAT_S16
/** @brief Saturate to int16: min(max(x, INT16_MIN), INT16_MAX). */
static inline int16_t pzc_sat_s16(int64_t x)
{
    int16_t y;
    if (x > (int64_t)INT16_MAX) {
        y = INT16_MAX;
    } else if (x < (int64_t)INT16_MIN) {
        y = INT16_MIN;
    } else {
        y = (int16_t)x;
    }
    return y;
}
#endif

#ifndef PZC_TARGET_SAT_U16
/** @brief Saturate to uint16 (e.g. a DAC code): min(max(x, 0), UINT16_MAX). */
static inline uint16_t pzc_sat_u16(int64_t x)
{
    uint16_t y;
    if (x > (int64_t)UINT16_MAX) {
        y = UINT16_MAX;
    } else if (x < 0) {
        y = 0u;
    } else {
        y = (uint16_t)x;
    }
    return y;
}
#endif

/** @} */

/**
 * @defgroup pzc_fixed_shift Shifts (the one rounding rule)
 * @ingroup pzc_fixed
 * @brief Right shifts that floor or round half up, and a saturating left shift.
 *
 * @par Scaling and overflow behaviour
 * Shifting a Q.f value right by n gives Q.(f - n); left by n gives Q.(f + n); the real value is
 * kept up to the rounding or the saturation. pzc_rshift_round_s64() is the one rounding rule,
 * round half up: the result minus x / 2^n lies in (-1/2, +1/2] (of the result's LSB), ties go
 * toward +infinity. pzc_asr_s64() floors instead (the result minus x / 2^n lies in (-1, 0]); it
 * is the building block, not a narrowing of its own. A right shift cannot overflow, for any n
 * (n >= 64 included); pzc_rshift_round_sat_s32() then saturates the rounded value to int32 (one
 * rounding, one saturation). The left shift is exact while |x * 2^n| fits int64 and saturates to
 * [PZC_S64_MIN, INT64_MAX] otherwise.
 * @{
 */

#ifndef PZC_TARGET_ASR_S64
/**
 * @brief Arithmetic shift right: floor(x / 2^n), for every n.
 *
 * For n >= 64 that is 0 when x >= 0 and -1 when x < 0 (|x| <= 2^63 < 2^n).
 */
static inline int64_t pzc_asr_s64(int64_t x, uint32_t n)
{
    int64_t y;
    if (n >= 64u) {
        y = (x < 0) ? INT64_C(-1) : INT64_C(0);
    } else if (x >= 0) {
        y = (int64_t)((uint64_t)x >> n);
    } else {
        /* x < 0: ~(uint64_t)x == -x - 1 in [0, 2^63 - 1], a non-negative value to shift. */
        y = -(int64_t)((~(uint64_t)x) >> n) - 1;
    }
    return y;
}
#endif

#ifndef PZC_TARGET_RSHIFT_ROUND_S64
/**
 * @brief Shift right with the rounding rule: floor(x / 2^n + 1/2), for every n.
 *
 * n = 0 returns x; n >= 64 returns 0 (|x / 2^n| <= 1/2 and floor(-1/2 + 1/2) = 0).
 * Does not add 2^(n-1) before shifting (that overflows near INT64_MAX): it takes
 * floor(x / 2^n), then adds 1 when the dropped fraction is >= 1/2, i.e. when bit n-1 of x
 * (two's complement, so also right for negative x) is set. The +1 cannot overflow:
 * floor(x / 2^n) <= 2^62 - 1 for n >= 1.
 */
static inline int64_t pzc_rshift_round_s64(int64_t x, uint32_t n)
{
    int64_t y;
    if (n == 0u) {
        y = x;
    } else if (n >= 64u) {
        y = 0;
    } else {
        const uint64_t half_bit = ((uint64_t)x >> (n - 1u)) & UINT64_C(1);
        y = pzc_asr_s64(x, n) + (int64_t)half_bit;
    }
    return y;
}
#endif

#ifndef PZC_TARGET_RSHIFT_ROUND_SAT_S32
/**
 * @brief Round then saturate: pzc_sat_s32(pzc_rshift_round_s64(x, n)).
 *
 * The usual narrowing of an int64 intermediate to int32 storage.
 */
static inline int32_t pzc_rshift_round_sat_s32(int64_t x, uint32_t n)
{
    return pzc_sat_s32(pzc_rshift_round_s64(x, n));
}
#endif

#ifndef PZC_TARGET_LSHIFT_SAT_S64
/**
 * @brief Shift left, saturated: min(max(x * 2^n, PZC_S64_MIN), INT64_MAX), for every n.
 *
 * C99 makes `x << n` undefined for negative x (and on overflow), so this checks the range
 * first and then multiplies by 2^n, which cannot overflow inside that range.
 */
static inline int64_t pzc_lshift_sat_s64(int64_t x, uint32_t n)
{
    int64_t y;
    if ((x == 0) || (n == 0u)) {
        y = x;
    } else if (n >= 63u) {
        y = (x > 0) ? INT64_MAX : PZC_S64_MIN; /* |x * 2^n| >= 2^63 */
    } else if (x > pzc_asr_s64(INT64_MAX, n)) {
        y = INT64_MAX;
    } else if (x < pzc_asr_s64(PZC_S64_MIN, n)) {
        y = PZC_S64_MIN; /* PZC_S64_MIN / 2^n, exact */
    } else {
        y = x * (int64_t)(UINT64_C(1) << n); /* 2^n <= 2^62 fits int64 */
    }
    return y;
}
#endif

/** @} */

/**
 * @defgroup pzc_fixed_add Saturated add and subtract (32-bit and 64-bit accumulation)
 * @ingroup pzc_fixed
 * @brief a + b and a - b that saturate instead of overflowing.
 *
 * @par Scaling and overflow behaviour
 * Both operands and the result share one Q format (align them with @ref pzc_fixed_shift first);
 * nothing rounds. The int32 forms are exact in int64 and then saturate to int32. The int64 forms
 * (the accumulators of product sums) detect the overflow before it can happen and return
 * INT64_MAX or PZC_S64_MIN instead: a sum that saturates stays at the end, never wraps.
 * @{
 */

#ifndef PZC_TARGET_ADD_SAT_S32
/** @brief a + b saturated to int32 (exact in int64, then the saturation rule). */
static inline int32_t pzc_add_sat_s32(int32_t a, int32_t b)
{
    return pzc_sat_s32((int64_t)a + (int64_t)b);
}
#endif

#ifndef PZC_TARGET_SUB_SAT_S32
/** @brief a - b saturated to int32 (exact in int64, then the saturation rule). */
static inline int32_t pzc_sub_sat_s32(int32_t a, int32_t b)
{
    return pzc_sat_s32((int64_t)a - (int64_t)b);
}
#endif

#ifndef PZC_TARGET_ADD_SAT_S64
/** @brief a + b saturated to int64; the overflow is detected before it can happen. */
static inline int64_t pzc_add_sat_s64(int64_t a, int64_t b)
{
    int64_t y;
    if ((b > 0) && (a > (INT64_MAX - b))) {
        y = INT64_MAX;
    } else if ((b < 0) && (a < (PZC_S64_MIN - b))) {
        y = PZC_S64_MIN;
    } else {
        y = a + b;
    }
    return y;
}
#endif

#ifndef PZC_TARGET_SUB_SAT_S64
/** @brief a - b saturated to int64; the overflow is detected before it can happen. */
static inline int64_t pzc_sub_sat_s64(int64_t a, int64_t b)
{
    int64_t y;
    if ((b < 0) && (a > (INT64_MAX + b))) {
        y = INT64_MAX;
    } else if ((b > 0) && (a < (PZC_S64_MIN + b))) {
        y = PZC_S64_MIN;
    } else {
        y = a - b;
    }
    return y;
}
#endif

/** @} */

/**
 * @defgroup pzc_fixed_mul Multiply and multiply-accumulate
 * @ingroup pzc_fixed
 * @brief Exact 32 x 32 -> 64-bit products, a Q-format multiply and a saturating MAC.
 *
 * @par Scaling and overflow behaviour
 * The product of Qa.m and Qb.k is exact in int64 with m + k fractional bits: |a * b| <= 2^62,
 * so it never overflows. pzc_mul_q_s32() shifts it right by m + k - r with the rounding rule and
 * saturates to int32 (one rounding, one saturation), giving Q.r. pzc_mac_s64() adds the exact
 * product to a 64-bit accumulator that saturates (@ref pzc_fixed_add); every product summed
 * must have the same m + k, and the sum is narrowed once at the end with
 * pzc_rshift_round_sat_s32().
 * @{
 */

#ifndef PZC_TARGET_MUL_S32_S32
/** @brief Exact product a * b (|a * b| <= 2^62, always fits int64). */
static inline int64_t pzc_mul_s32_s32(int32_t a, int32_t b)
{
    return (int64_t)a * (int64_t)b;
}
#endif

#ifndef PZC_TARGET_MUL_Q_S32
/**
 * @brief Q-format multiply: pzc_sat_s32(pzc_rshift_round_s64(a * b, shift)).
 *
 * Qa.m * Qb.k is exact in Q(a+b).(m+k); shift = m + k - r gives a Q.r result.
 * One rounding (round half up), one saturation.
 */
static inline int32_t pzc_mul_q_s32(int32_t a, int32_t b, uint32_t shift)
{
    return pzc_rshift_round_sat_s32(pzc_mul_s32_s32(a, b), shift);
}
#endif

#ifndef PZC_TARGET_MAC_S64
/**
 * @brief Multiply-accumulate: pzc_add_sat_s64(acc, a * b).
 *
 * The product is exact; the accumulation saturates to int64 instead of overflowing.
 * Narrow the final accumulator once, with pzc_rshift_round_sat_s32().
 */
static inline int64_t pzc_mac_s64(int64_t acc, int32_t a, int32_t b)
{
    return pzc_add_sat_s64(acc, pzc_mul_s32_s32(a, b));
}
#endif

/** @} */

/**
 * @defgroup pzc_fixed_minmax Min, max and clamp
 * @ingroup pzc_fixed
 * @brief Comparisons of int32 values: the limits of a declared range.
 *
 * @par Scaling and overflow behaviour
 * Operands and result share one Q format; the result is one of the operands, exactly: nothing
 * rounds, nothing overflows. pzc_clamp_s32() with lo > hi returns hi.
 * @{
 */

#ifndef PZC_TARGET_MIN_S32
/** @brief The smaller of a and b. */
static inline int32_t pzc_min_s32(int32_t a, int32_t b)
{
    return (a < b) ? a : b;
}
#endif

#ifndef PZC_TARGET_MAX_S32
/** @brief The larger of a and b. */
static inline int32_t pzc_max_s32(int32_t a, int32_t b)
{
    return (a > b) ? a : b;
}
#endif

#ifndef PZC_TARGET_CLAMP_S32
/**
 * @brief Clamp: pzc_min_s32(pzc_max_s32(x, lo), hi).
 *
 * Defined for lo > hi too: the result is then hi.
 */
static inline int32_t pzc_clamp_s32(int32_t x, int32_t lo, int32_t hi)
{
    return pzc_min_s32(pzc_max_s32(x, lo), hi);
}
#endif

/** @} */

/**
 * @defgroup pzc_fixed_mod Modular 64-bit accumulation (for sums proven not to overflow)
 * @ingroup pzc_fixed
 * @brief Product sums computed modulo 2^64 in uint64_t, and the conversion back to int64.
 *
 * @par Scaling and overflow behaviour
 * Each term pzc_term_u64(a, b, n) is the product a * b (Q.(m+k)) rounded half up to Q.(m+k-n),
 * like pzc_rshift_round_s64(), plus the offset 2^(62-n); the shift count n must be in 0..62
 * (the generator emits no other; for n >= 64 the shift in it would be undefined). The terms
 * are added modulo 2^64: unsigned arithmetic wraps by definition, so nothing saturates here.
 * The result is exact only when the true sum fits int64, which the design proves for every
 * product sum it emits in this form (|bias| + sum 2^(62 - n_i) < 2^63); then it equals the
 * saturating sum of @ref pzc_fixed_add, whose saturation would never act. pzc_u64_to_s64()
 * reads the two's complement bits back without an implementation-defined conversion.
 * @{
 */

#ifndef PZC_TARGET_U64_TO_S64
/**
 * @brief The int64 value whose two's complement bits are v: v for v <= INT64_MAX, else v - 2^64.
 *
 * Converting such a v to int64_t directly is implementation-defined in C99; this is not, and
 * compilers reduce it to a plain move.
 */
static inline int64_t pzc_u64_to_s64(uint64_t v)
{
    int64_t y;
    if (v <= (uint64_t)INT64_MAX) {
        y = (int64_t)v;
    } else {
        const uint64_t below = ~v; /* -v - 1 + 2^64, in [0, 2^63 - 1] */
        y = -(int64_t)below - 1;
    }
    return y;
}
#endif

#ifndef PZC_TARGET_TERM_U64
/**
 * @brief One rounded product term in offset form: floor((a*b) / 2^n + 1/2) + 2^(62-n), n in 0..62.
 *
 * The product is moved up by 2^62 (plus the rounding half) in unsigned arithmetic, where it
 * lands in [0, 2^64) without wrapping, so the shift is exact. A product sum adds such terms
 * modulo 2^64 and subtracts the offsets once; the generated code uses it only where the
 * design proves the true sum fits int64, and then the result is exact.
 */
static inline uint64_t pzc_term_u64(int32_t a, int32_t b, uint32_t n)
{
    const uint64_t two62 = (uint64_t)0x4000000000000000u;
    const uint64_t half = (n > 0u) ? ((uint64_t)two62 >> (63u - n)) : 0u; /* 2^(n-1) */
    return ((uint64_t)pzc_mul_s32_s32(a, b) + (two62 + half)) >> n;
}
#endif

/** @} */

/**
 * @defgroup pzc_fixed_normal The normal form: 32-bit accumulation with wrap-around
 * @ingroup pzc_fixed
 * @brief The primitives of a normal-form dot (docs/fixed-point.md): sums modulo 2^32, exact
 * products, and the rounded high word of a 32 x 32-bit product.
 *
 * @par Scaling and overflow behaviour
 * pzc_mulhr_s32(a, b) is floor(a * b / 2^32 + 1/2), the one rounding rule at a shift of 32: for
 * Qa.m times Qb.k it gives Q.(m + k - 32), and it always fits int32 (|a * b| <= 2^62). The add,
 * subtract and multiply-accumulate forms wrap modulo 2^32: unsigned arithmetic wraps by
 * definition, and pzc_u32_to_s32() reads the bits back without an implementation-defined
 * conversion. They never saturate. The generated step uses them only where the design proves
 * the true result inside the word, and there they are exact. pzc_clamp_s64_s32() clamps a
 * 64-bit sum to [lo, hi] inside int32 (the clamp then is the only saturation).
 * @{
 */

#ifndef PZC_TARGET_U32_TO_S32
/** @brief The int32 value whose two's complement bits are v: v for v <= INT32_MAX, else v - 2^32. */
static inline int32_t pzc_u32_to_s32(uint32_t v)
{
    int32_t y;
    if (v <= (uint32_t)INT32_MAX) {
        y = (int32_t)v;
    } else {
        const uint32_t below = ~v; /* -v - 1 + 2^32, in [0, 2^31 - 1] */
        y = -(int32_t)below - 1;
    }
    return y;
}
#endif

#ifndef PZC_TARGET_ADD_S32
/** @brief a + b modulo 2^32 (wraps, never saturates). */
static inline int32_t pzc_add_s32(int32_t a, int32_t b)
{
    return pzc_u32_to_s32((uint32_t)a + (uint32_t)b);
}
#endif

#ifndef PZC_TARGET_SUB_S32
/** @brief a - b modulo 2^32 (wraps, never saturates). */
static inline int32_t pzc_sub_s32(int32_t a, int32_t b)
{
    return pzc_u32_to_s32((uint32_t)a - (uint32_t)b);
}
#endif

#ifndef PZC_TARGET_MLA_S32
/**
 * @brief acc + a * b modulo 2^32 (MLA): the low word of the product, added with wrap-around.
 *
 * The 1u factor keeps the product unsigned whatever the width of int (C99 would promote two
 * uint32_t operands to a signed int wider than 32 bits).
 */
static inline int32_t pzc_mla_s32(int32_t acc, int32_t a, int32_t b)
{
    return pzc_u32_to_s32((uint32_t)acc + (uint32_t)(1u * (uint32_t)a * (uint32_t)b));
}
#endif

#ifndef PZC_TARGET_MULHR_S32
/**
 * @brief floor(a * b / 2^32 + 1/2) (SMMULR): the rounded high word of the exact product.
 *
 * a * b + 2^62 + 2^31 lies in [2^32, 2^63 + 2^31]: moved up by 2^62 it is non-negative and
 * below 2^64, so the unsigned shift is exact, and its high word is the result plus 2^30.
 */
static inline int32_t pzc_mulhr_s32(int32_t a, int32_t b)
{
    const uint64_t high = ((uint64_t)pzc_mul_s32_s32(a, b) + UINT64_C(0x4000000080000000)) >> 32;
    return (int32_t)((int64_t)high - INT64_C(0x40000000));
}
#endif

#ifndef PZC_TARGET_MLAHR_S32
/** @brief acc + floor(a * b / 2^32 + 1/2) modulo 2^32 (SMMLAR). */
static inline int32_t pzc_mlahr_s32(int32_t acc, int32_t a, int32_t b)
{
    return pzc_add_s32(acc, pzc_mulhr_s32(a, b));
}
#endif

#ifndef PZC_TARGET_CLAMP_S64_S32
/** @brief min(max(x, lo), hi) of a 64-bit sum, for lo <= hi in int32: exact, never wraps. */
static inline int32_t pzc_clamp_s64_s32(int64_t x, int32_t lo, int32_t hi)
{
    int32_t y;
    if (x < (int64_t)lo) {
        y = lo;
    } else if (x > (int64_t)hi) {
        y = hi;
    } else {
        y = (int32_t)x;
    }
    return y;
}
#endif

/** @} */

#endif /* PZC_FIXED_H */
