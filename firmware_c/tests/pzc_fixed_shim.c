/*
 * Test shim: exports each static inline function of pzc_fixed.h as a real symbol, so the
 * Python tests can call it through ctypes from a shared library.
 *
 *   pzc_test_<name>(...)             one call, same signature as pzc_<name>
 *   pzc_test_<name>_v(..., out, n)   the same over arrays (out[i] = f(in[i]...)), because one
 *                                    ctypes call per case is too slow for 200k random cases
 *
 * Host-only code: size_t for the array length is fine here, the firmware never sees it.
 */
#include <stddef.h>
#include <stdint.h>

#include "../pzc_fixed.h"

/* Scalar export and array loop for a function of one, two or three arguments. */
#define PZC_SHIM1(ret, name, t1)                                                            \
    ret pzc_test_##name(t1 a);                                                              \
    ret pzc_test_##name(t1 a) { return pzc_##name(a); }                                     \
    void pzc_test_##name##_v(const t1 *a, ret *out, size_t n);                              \
    void pzc_test_##name##_v(const t1 *a, ret *out, size_t n)                               \
    {                                                                                       \
        for (size_t i = 0; i < n; ++i) { out[i] = pzc_##name(a[i]); }                       \
    }

#define PZC_SHIM2(ret, name, t1, t2)                                                        \
    ret pzc_test_##name(t1 a, t2 b);                                                        \
    ret pzc_test_##name(t1 a, t2 b) { return pzc_##name(a, b); }                            \
    void pzc_test_##name##_v(const t1 *a, const t2 *b, ret *out, size_t n);                 \
    void pzc_test_##name##_v(const t1 *a, const t2 *b, ret *out, size_t n)                  \
    {                                                                                       \
        for (size_t i = 0; i < n; ++i) { out[i] = pzc_##name(a[i], b[i]); }                 \
    }

#define PZC_SHIM3(ret, name, t1, t2, t3)                                                    \
    ret pzc_test_##name(t1 a, t2 b, t3 c);                                                  \
    ret pzc_test_##name(t1 a, t2 b, t3 c) { return pzc_##name(a, b, c); }                   \
    void pzc_test_##name##_v(const t1 *a, const t2 *b, const t3 *c, ret *out, size_t n);    \
    void pzc_test_##name##_v(const t1 *a, const t2 *b, const t3 *c, ret *out, size_t n)     \
    {                                                                                       \
        for (size_t i = 0; i < n; ++i) { out[i] = pzc_##name(a[i], b[i], c[i]); }           \
    }

PZC_SHIM1(int32_t, sat_s32, int64_t)
PZC_SHIM1(int16_t, sat_s16, int64_t)
PZC_SHIM1(uint16_t, sat_u16, int64_t)

PZC_SHIM2(int64_t, asr_s64, int64_t, uint32_t)
PZC_SHIM2(int64_t, rshift_round_s64, int64_t, uint32_t)
PZC_SHIM2(int32_t, rshift_round_sat_s32, int64_t, uint32_t)
PZC_SHIM2(int64_t, lshift_sat_s64, int64_t, uint32_t)

PZC_SHIM2(int32_t, add_sat_s32, int32_t, int32_t)
PZC_SHIM2(int32_t, sub_sat_s32, int32_t, int32_t)
PZC_SHIM2(int64_t, add_sat_s64, int64_t, int64_t)
PZC_SHIM2(int64_t, sub_sat_s64, int64_t, int64_t)

PZC_SHIM2(int64_t, mul_s32_s32, int32_t, int32_t)
PZC_SHIM3(int32_t, mul_q_s32, int32_t, int32_t, uint32_t)
PZC_SHIM3(int64_t, mac_s64, int64_t, int32_t, int32_t)

PZC_SHIM2(int32_t, min_s32, int32_t, int32_t)
PZC_SHIM2(int32_t, max_s32, int32_t, int32_t)
PZC_SHIM3(int32_t, clamp_s32, int32_t, int32_t, int32_t)
