/**
 * @file pzc_fixed_armv7em.h
 * @brief Target header for the Armv7E-M DSP extension (Cortex-M4, Cortex-M7).
 *
 * Named at compile time, it replaces the primitives of pzc_fixed.h that one DSP instruction
 * computes exactly:
 *     -DPZC_FIXED_TARGET_HEADER='"pzc_fixed_armv7em.h"'
 *
 * | primitive          | instruction                   | how                       |
 * |--------------------|-------------------------------|---------------------------|
 * | pzc_mlahr_s32      | SMMLAR Rd, Rn, Rm, Ra         | inline asm (no ACLE form) |
 * | pzc_mulhr_s32      | SMMULR Rd, Rn, Rm             | inline asm (no ACLE form) |
 * | pzc_add_sat_s32    | QADD Rd, Rm, Rn               | ACLE __qadd               |
 * | pzc_sub_sat_s32    | QSUB Rd, Rm, Rn               | ACLE __qsub               |
 *
 * Not replaced: pzc_mla_s32 (gcc already emits MLA for the portable form); pzc_sat_s32,
 * pzc_sat_s16 and pzc_sat_u16 (their input is int64: SSAT/USAT saturate a 32-bit register, so
 * they would give other bits for an input outside int32); pzc_clamp_s32 and pzc_clamp_s64_s32
 * (run-time bounds, not a power of two); the int64 forms (no single instruction).
 *
 * @par Scaling and Overflow Behavior
 * The same bits as the portable definitions in pzc_fixed.h, for every input: SMMULR is
 * floor(a * b / 2^32 + 1/2) (it adds 0x80000000 to the exact 64-bit product and keeps the high
 * word), which always fits int32; SMMLAR adds the accumulator to that high word modulo 2^32
 * (it adds acc * 2^32 to the rounded product and keeps the high word, the carry out is dropped).
 * QADD and QSUB compute a + b and a - b exactly and clamp to [INT32_MIN, INT32_MAX]; they also
 * set the sticky Q flag in APSR, which nothing here reads. The Q formats are those of the
 * portable forms. firmware_c/tests/pzc_fixed_armv7em_check.c compares each replacement with
 * the rule in plain 64-bit arithmetic, on extreme and random inputs.
 */
#ifndef PZC_FIXED_ARMV7EM_H
#define PZC_FIXED_ARMV7EM_H

#ifndef __ARM_FEATURE_DSP
#error "pzc_fixed_armv7em.h needs the Armv7E-M DSP extension (__ARM_FEATURE_DSP), e.g. -mcpu=cortex-m4"
#endif

#include <stdint.h>
#include <arm_acle.h>

#define PZC_TARGET_MULHR_S32 1
/** @brief floor(a * b / 2^32 + 1/2): SMMULR. */
static inline int32_t pzc_mulhr_s32(int32_t a, int32_t b)
{
    int32_t y;
    __asm__("smmulr %0, %1, %2" : "=r"(y) : "r"(a), "r"(b));
    return y;
}

#define PZC_TARGET_MLAHR_S32 1
/** @brief acc + floor(a * b / 2^32 + 1/2) modulo 2^32: SMMLAR. */
static inline int32_t pzc_mlahr_s32(int32_t acc, int32_t a, int32_t b)
{
    int32_t y;
    __asm__("smmlar %0, %1, %2, %3" : "=r"(y) : "r"(a), "r"(b), "r"(acc));
    return y;
}

#define PZC_TARGET_ADD_SAT_S32 1
/** @brief a + b clamped to int32: QADD. */
static inline int32_t pzc_add_sat_s32(int32_t a, int32_t b)
{
    return __qadd(a, b);
}

#define PZC_TARGET_SUB_SAT_S32 1
/** @brief a - b clamped to int32: QSUB. */
static inline int32_t pzc_sub_sat_s32(int32_t a, int32_t b)
{
    return __qsub(a, b);
}

#endif /* PZC_FIXED_ARMV7EM_H */
