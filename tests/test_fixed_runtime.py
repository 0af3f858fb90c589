"""The fixed-point C runtime (firmware_c/pzc_fixed.h) against an independent Python model.

The model below is written with Python's unbounded integers straight from each function's
rule (floor division, explicit clamping); it does not copy the C bit manipulations, so an
agreement is evidence for both. Every function is checked over a cross product of extreme
inputs (type limits, powers of two and their neighbours, every shift 0..63 and larger ones,
rounding ties) and a large random set, through the shim library built by gcc and by clang
with warnings as errors. A sanitizer build runs the same extreme inputs, and two static
checks stand in for the 16-bit-int targets the host cannot run.
"""

import ctypes
import functools
import itertools
import os
import re
import shutil
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import STRICT, missing_tool

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware_c"
HEADER = FIRMWARE / "pzc_fixed.h"
SHIM = FIRMWARE / "tests" / "pzc_fixed_shim.c"

COMPILERS = ["gcc", "clang"]

S16 = (-(2**15), 2**15 - 1)
U16 = (0, 2**16 - 1)
S32 = (-(2**31), 2**31 - 1)
S64 = (-(2**63), 2**63 - 1)
U32_MAX = 2**32 - 1

N_RANDOM = 200_000


# ---- independent model --------------------------------------------------------------------

def clamp(x, lim):
    """The saturation rule: clamp to the type's range."""
    return min(max(x, lim[0]), lim[1])


def pow2(n):
    """2**n for a shift count. For |x| < 2**63 every n >= 64 gives the same floor(x / 2**n),
    rounding and saturation results, so huge counts (up to 2**32 - 1) are evaluated at 200
    instead of building a 2**32-bit integer."""
    return 2 ** min(n, 200)


def m_asr(x, n):
    return x // pow2(n)  # Python's // is floor division


def m_rshift_round(x, n):
    # floor(x / 2**n + 1/2) == floor((2x + 2**n) / 2**(n+1)), exact in unbounded integers
    return (2 * x + pow2(n)) // (2 * pow2(n))


def m_lshift_sat(x, n):
    return clamp(x * pow2(n), S64)


MODEL = {
    "sat_s32": lambda x: clamp(x, S32),
    "sat_s16": lambda x: clamp(x, S16),
    "sat_u16": lambda x: clamp(x, U16),
    "asr_s64": m_asr,
    "rshift_round_s64": m_rshift_round,
    "rshift_round_sat_s32": lambda x, n: clamp(m_rshift_round(x, n), S32),
    "lshift_sat_s64": m_lshift_sat,
    "add_sat_s32": lambda a, b: clamp(a + b, S32),
    "sub_sat_s32": lambda a, b: clamp(a - b, S32),
    "add_sat_s64": lambda a, b: clamp(a + b, S64),
    "sub_sat_s64": lambda a, b: clamp(a - b, S64),
    "mul_s32_s32": lambda a, b: a * b,
    "mul_q_s32": lambda a, b, n: clamp(m_rshift_round(a * b, n), S32),
    "mac_s64": lambda acc, a, b: clamp(acc + a * b, S64),
    "min_s32": min,
    "max_s32": max,
    "clamp_s32": lambda x, lo, hi: min(max(x, lo), hi),
}


def test_model_rules_on_hand_examples():
    """The model itself, on values worked out by hand."""
    assert m_rshift_round(5, 1) == 3 and m_rshift_round(-5, 1) == -2  # ties toward +inf
    assert m_rshift_round(-6, 2) == -1 and m_rshift_round(-7, 2) == -2
    assert m_rshift_round(S64[1], 1) == 2**62 and m_rshift_round(S64[0], 64) == 0
    assert m_asr(-1, 1) == -1 and m_asr(-1, U32_MAX) == -1 and m_asr(7, 64) == 0
    assert m_lshift_sat(-1, 63) == S64[0] and m_lshift_sat(1, 63) == S64[1]
    assert MODEL["mul_q_s32"](S32[0], S32[0], 0) == S32[1]


# ---- C signatures (argument dtypes, result dtype), as in pzc_fixed.h ------------------------

I16, U16T, I32, I64, U32 = np.int16, np.uint16, np.int32, np.int64, np.uint32
SIGNATURES = {
    "sat_s32": ((I64,), I32),
    "sat_s16": ((I64,), I16),
    "sat_u16": ((I64,), U16T),
    "asr_s64": ((I64, U32), I64),
    "rshift_round_s64": ((I64, U32), I64),
    "rshift_round_sat_s32": ((I64, U32), I32),
    "lshift_sat_s64": ((I64, U32), I64),
    "add_sat_s32": ((I32, I32), I32),
    "sub_sat_s32": ((I32, I32), I32),
    "add_sat_s64": ((I64, I64), I64),
    "sub_sat_s64": ((I64, I64), I64),
    "mul_s32_s32": ((I32, I32), I64),
    "mul_q_s32": ((I32, I32, U32), I32),
    "mac_s64": ((I64, I32, I32), I64),
    "min_s32": ((I32, I32), I32),
    "max_s32": ((I32, I32), I32),
    "clamp_s32": ((I32, I32, I32), I32),
}
assert SIGNATURES.keys() == MODEL.keys()

CTYPE = {I16: ctypes.c_int16, U16T: ctypes.c_uint16, I32: ctypes.c_int32,
         I64: ctypes.c_int64, U32: ctypes.c_uint32}


# ---- inputs ---------------------------------------------------------------------------------

def _edges(lim):
    """0, +-1, +-2, the type's limits, powers of two and their neighbours, inside lim."""
    v = {0, 1, -1, 2, -2, lim[0], lim[0] + 1, lim[1], lim[1] - 1}
    for k in range(64):
        for p in (2**k, -(2**k)):
            v.update((p - 1, p, p + 1))
    return sorted(x for x in v if lim[0] <= x <= lim[1])


EDGE64 = _edges(S64)
EDGE32 = _edges(S32)
SHIFTS = list(range(70)) + [100, 127, 128, 255, 256, 2**31 - 1, 2**31, U32_MAX]
# smaller sets for the three-argument cross products
FEW32 = sorted({0, 1, -1, 2, -2, 3, -3, S32[0], S32[0] + 1, S32[1], S32[1] - 1, 46341, -46341,
                2**15, -(2**15), 2**15 - 1, 2**16, -(2**16), 2**30, -(2**30), 12345, -54321})
FEW64 = sorted({0, 1, -1, S64[0], S64[0] + 1, S64[1], S64[1] - 1, 2**62, -(2**62), 2**62 - 1,
                1 - 2**62, 2**31, -(2**31), S64[1] - 2**62, S64[0] + 2**62})
FEW_SHIFTS = list(range(66)) + [100, U32_MAX]


def _ties():
    """(x, n) at and next to the rounding ties x = q*2**n + 2**(n-1), q small and near the
    int64 limits."""
    out = []
    for n in range(1, 64):
        qmin, qmax = S64[0] // 2**n, S64[1] // 2**n
        for q in (qmin, qmin + 1, -3, -2, -1, 0, 1, 2, 3, qmax - 1, qmax):
            for d in (-1, 0, 1):
                x = q * 2**n + 2 ** (n - 1) + d
                if S64[0] <= x <= S64[1]:
                    out.append((x, n))
    return out


def extreme_cases(name):
    """Tuples of arguments: cross products of the extreme sets for this signature."""
    arg_types, _ = SIGNATURES[name]
    if arg_types == (I64,):
        return [(x,) for x in EDGE64]
    if arg_types == (I64, U32):
        return list(itertools.product(EDGE64, SHIFTS)) + _ties()
    if arg_types == (I32, I32):
        return list(itertools.product(EDGE32, EDGE32))
    if arg_types == (I64, I64):
        return list(itertools.product(EDGE64, EDGE64))
    if arg_types == (I32, I32, U32):
        return list(itertools.product(FEW32, FEW32, FEW_SHIFTS))
    if arg_types == (I64, I32, I32):
        return list(itertools.product(FEW64, FEW32, FEW32))
    if arg_types == (I32, I32, I32):
        return list(itertools.product(FEW32, FEW32, FEW32))
    raise AssertionError(name)


def _random_arg(rng, dtype, n):
    """Half uniform over the type, half with a random magnitude (uniform value shifted right
    by 0..bits-1) so that small values and every bit width are well represented. Shift counts
    are mostly 0..63, some up to 2**32 - 1."""
    if dtype is U32:
        small = rng.integers(0, 64, n)
        large = rng.integers(64, U32_MAX, n, endpoint=True)
        return np.where(rng.random(n) < 0.95, small, large).astype(U32)
    info = np.iinfo(dtype)
    full = rng.integers(info.min, info.max, n, endpoint=True, dtype=np.int64)
    spread = full >> rng.integers(0, info.bits, n)  # numpy's own shift, only to make inputs
    return np.where(rng.random(n) < 0.5, full, spread).astype(dtype)


@functools.lru_cache(maxsize=None)
def cases(name):
    """(argument arrays, expected results) over the extreme and the random inputs.
    Computed once per function and shared by both compilers."""
    arg_types, ret = SIGNATURES[name]
    ext = extreme_cases(name)
    columns = [np.array(col, dtype=t) for col, t in zip(zip(*ext), arg_types)]
    rng = np.random.default_rng(zlib.crc32(name.encode()))  # fixed seed per function
    columns = [np.concatenate([c, _random_arg(rng, t, N_RANDOM)])
               for c, t in zip(columns, arg_types)]
    f = MODEL[name]
    values = [f(*args) for args in zip(*(c.tolist() for c in columns))]
    info = np.iinfo(ret)  # a model result outside the C result type is a model error
    assert info.min <= min(values) and max(values) <= info.max, name
    expected = np.array(values, dtype=ret)
    return columns, expected, len(ext)


# ---- building and calling the shim ----------------------------------------------------------

def _have(cc):
    return shutil.which(cc) is not None


def _compile(cc, args, cwd):
    res = subprocess.run([cc, *args], cwd=cwd, capture_output=True, text=True)
    assert res.returncode == 0, f"{cc} {' '.join(args)}\n{res.stdout}{res.stderr}"


@pytest.fixture(scope="module", params=COMPILERS)
def shim(request, tmp_path_factory):
    cc = request.param
    if not _have(cc):
        missing_tool(cc, "this compiler's build is untested")
    out = tmp_path_factory.mktemp(f"pzc_{cc}") / "libpzc_fixed_shim.so"
    _compile(cc, [*STRICT, "-O2", "-fPIC", "-shared", str(SHIM), "-o", str(out)], out.parent)
    return ctypes.CDLL(str(out))


def call_vector(lib, name, columns):
    _, ret = SIGNATURES[name]
    fn = getattr(lib, f"pzc_test_{name}_v")
    fn.argtypes = [ctypes.c_void_p] * (len(columns) + 1) + [ctypes.c_size_t]
    fn.restype = None
    columns = [np.ascontiguousarray(c) for c in columns]  # kept alive over the call
    out = np.empty(len(columns[0]), dtype=ret)
    fn(*(c.ctypes.data for c in columns), out.ctypes.data, out.size)
    return out


def assert_equal_results(name, columns, got, expected):
    bad = np.flatnonzero(got != expected)
    if bad.size:
        rows = [f"  {name}{tuple(int(c[i]) for c in columns)}: C {int(got[i])}, "
                f"model {int(expected[i])}" for i in bad[:10]]
        pytest.fail(f"{bad.size} of {got.size} cases differ:\n" + "\n".join(rows))


@pytest.mark.parametrize("name", list(SIGNATURES))
def test_function_matches_model(shim, name):
    columns, expected, _ = cases(name)
    assert_equal_results(name, columns, call_vector(shim, name, columns), expected)


@pytest.mark.parametrize("name", list(SIGNATURES))
def test_scalar_export_matches_model(shim, name):
    """The one-call exports (as firmware calls them), with the ctypes types of the C
    signature, on a sample of the extreme cases."""
    arg_types, ret = SIGNATURES[name]
    fn = getattr(shim, f"pzc_test_{name}")
    fn.argtypes = [CTYPE[t] for t in arg_types]
    fn.restype = CTYPE[ret]
    ext = extreme_cases(name)
    for args in ext[:: max(1, len(ext) // 300)]:
        assert fn(*args) == MODEL[name](*args), (name, args)


# ---- sanitizers -----------------------------------------------------------------------------

# The driver reads the arrays of one function from stdin (a uint64 count, each argument
# array, then a zeroed result array, so one loader serves all), runs the shim's array entry
# point on them and writes the results to stdout.
DRIVER = r"""
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FUNCS(X1, X2, X3)                                                              \
    X1(int32_t, sat_s32, int64_t) X1(int16_t, sat_s16, int64_t)                        \
    X1(uint16_t, sat_u16, int64_t)                                                     \
    X2(int64_t, asr_s64, int64_t, uint32_t) X2(int64_t, rshift_round_s64, int64_t, uint32_t) \
    X2(int32_t, rshift_round_sat_s32, int64_t, uint32_t)                               \
    X2(int64_t, lshift_sat_s64, int64_t, uint32_t)                                     \
    X2(int32_t, add_sat_s32, int32_t, int32_t) X2(int32_t, sub_sat_s32, int32_t, int32_t) \
    X2(int64_t, add_sat_s64, int64_t, int64_t) X2(int64_t, sub_sat_s64, int64_t, int64_t) \
    X2(int64_t, mul_s32_s32, int32_t, int32_t)                                         \
    X3(int32_t, mul_q_s32, int32_t, int32_t, uint32_t)                                 \
    X3(int64_t, mac_s64, int64_t, int32_t, int32_t)                                    \
    X2(int32_t, min_s32, int32_t, int32_t) X2(int32_t, max_s32, int32_t, int32_t)      \
    X3(int32_t, clamp_s32, int32_t, int32_t, int32_t)

#define DECL1(r, f, a) void pzc_test_##f##_v(const a *, r *, size_t);
#define DECL2(r, f, a, b) void pzc_test_##f##_v(const a *, const b *, r *, size_t);
#define DECL3(r, f, a, b, c) void pzc_test_##f##_v(const a *, const b *, const c *, r *, size_t);
FUNCS(DECL1, DECL2, DECL3)

static size_t n;

static void *load(size_t size)
{
    void *p = malloc(n * size + 1u);
    if (p == NULL || fread(p, size, n, stdin) != n) { exit(3); }
    return p;
}

static int emit(const void *p, size_t size)
{
    return fwrite(p, size, n, stdout) == n ? 0 : 4;
}

#define RUN1(r, f, a) if (strcmp(name, #f) == 0) {                                     \
        a *x = load(sizeof *x); r *o = load(sizeof *o);                                \
        pzc_test_##f##_v(x, o, n); rc = emit(o, sizeof *o); free(x); free(o); }
#define RUN2(r, f, a, b) if (strcmp(name, #f) == 0) {                                  \
        a *x = load(sizeof *x); b *y = load(sizeof *y); r *o = load(sizeof *o);        \
        pzc_test_##f##_v(x, y, o, n); rc = emit(o, sizeof *o); free(x); free(y); free(o); }
#define RUN3(r, f, a, b, c) if (strcmp(name, #f) == 0) {                               \
        a *x = load(sizeof *x); b *y = load(sizeof *y); c *z = load(sizeof *z);        \
        r *o = load(sizeof *o);                                                        \
        pzc_test_##f##_v(x, y, z, o, n); rc = emit(o, sizeof *o);                      \
        free(x); free(y); free(z); free(o); }

int main(int argc, char **argv)
{
    uint64_t count;
    const char *name;
    int rc = 2; /* unknown function name */
    if (argc != 2 || fread(&count, sizeof count, 1, stdin) != 1) { return 1; }
    name = argv[1];
    n = (size_t)count;
    FUNCS(RUN1, RUN2, RUN3)
    return rc;
}
"""

SANITIZE = {
    "gcc": ["-fsanitize=undefined,address", "-fno-sanitize-recover=all"],
    # clang also checks implicit conversions that change a value, and unsigned wrap-around
    "clang": ["-fsanitize=undefined,address,integer,implicit-conversion",
              "-fno-sanitize-recover=all"],
}


@pytest.mark.parametrize("cc", COMPILERS)
def test_sanitized_build_on_extreme_inputs(cc, tmp_path):
    if not _have(cc):
        missing_tool(cc)
    probe = tmp_path / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    res = subprocess.run([cc, *SANITIZE[cc], str(probe), "-o", str(tmp_path / "probe")],
                         capture_output=True, text=True)
    if res.returncode != 0:
        missing_tool(f"{cc}'s sanitizer runtime", "libubsan/libasan or libclang-rt: "
                    f"{res.stderr.strip()[:200]}")
    (tmp_path / "driver.c").write_text(DRIVER)
    exe = tmp_path / "driver"
    _compile(cc, [*STRICT, "-O1", "-g", "-fno-omit-frame-pointer", *SANITIZE[cc],
                  str(SHIM), str(tmp_path / "driver.c"), "-o", str(exe)], tmp_path)
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=0:abort_on_error=0",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    for name, (arg_types, ret) in SIGNATURES.items():
        ext = extreme_cases(name)
        columns = [np.array(col, dtype=t) for col, t in zip(zip(*ext), arg_types)]
        stdin = (np.uint64(len(ext)).tobytes() + b"".join(c.tobytes() for c in columns)
                 + np.zeros(len(ext), dtype=ret).tobytes())
        res = subprocess.run([str(exe), name], input=stdin, capture_output=True, env=env)
        report = res.stderr.decode(errors="replace")
        clean = "runtime error" not in report and "Sanitizer" not in report
        assert res.returncode == 0 and clean, f"{name}: exit {res.returncode}\n{report[:3000]}"
        got = np.frombuffer(res.stdout, dtype=ret)
        expected = cases(name)[1][: len(ext)]
        assert_equal_results(name, columns, got, expected)


# ---- checks for targets where int is 16 bits ------------------------------------------------

def _code_only(text):
    """The header without comments (block and line) and string/char literals."""
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"//[^\n]*", " ", text)
    return re.sub(r"\"(\\.|[^\"\\])*\"|'(\\.|[^'\\])*'", " ", text)


def test_header_uses_fixed_width_types_only():
    """The host's int is 32 bits, so it cannot show what the code computes where int is 16
    bits (AVR, MSP430, some DSPs). This lexical check stands in: no plain int/long/short/char
    or signed/unsigned type appears in the code (only int16_t ... uint64_t), and no bare
    literal, whose type is int, is shifted (`1 << 20` overflows a 16-bit int)."""
    code = _code_only(HEADER.read_text())
    plain = re.findall(r"\b(?:int|long|short|char|signed|unsigned)\b", code)
    assert not plain, f"plain C integer types in pzc_fixed.h code: {sorted(set(plain))}"
    shifted = re.findall(r"(?<![\w.])\d+[uUlL]*\s*<<", code)
    assert not shifted, f"shift of a bare int literal in pzc_fixed.h: {shifted}"


def test_header_right_shifts_only_unsigned_values():
    """`>>` of a negative signed value is implementation-defined and gives the expected
    arithmetic shift on gcc and clang, so no test run can catch it. Heuristic lexical check:
    every `>>` in the code shifts an expression that starts with a cast to uint64_t."""
    for line in _code_only(HEADER.read_text()).splitlines():
        for m in re.finditer(r">>", line):
            assert "(uint64_t)" in line[: m.start()], f"`>>` of a non-uint64_t: {line.strip()}"


def test_lexical_check_catches_plain_int():
    """The check above is not vacuous."""
    bad = "/* int in a comment is fine */ static inline int f(long x) { return 1 << x; }"
    code = _code_only(bad)
    assert re.findall(r"\b(?:int|long)\b", code) == ["int", "long"]
    assert re.findall(r"(?<![\w.])\d+[uUlL]*\s*<<", code)


@pytest.mark.parametrize("target", [["--target=msp430"],
                                    ["--target=avr", "-mmcu=atmega328p",
                                     "-Wno-avr-rtlib-linking-quirks"]],
                         ids=["msp430", "avr"])
def test_header_compiles_warning_free_with_16_bit_int(target, tmp_path):
    """clang can type-check (not run) for 16-bit-int targets: the header must be free of
    conversion warnings there too. The typedef fails to compile unless int is 16 bits."""
    if not _have("clang"):
        missing_tool("clang")
    src = tmp_path / "int16.c"
    src.write_text('#include "pzc_fixed.h"\n'
                   "typedef char int_is_16_bits[(sizeof(int) == 2) ? 1 : -1];\n")
    res = subprocess.run(["clang", *target, "-ffreestanding", *STRICT, f"-I{FIRMWARE}",
                          "-fsyntax-only", str(src)], capture_output=True, text=True)
    if "unknown target" in res.stderr or "unable to create target" in res.stderr:
        missing_tool(f"clang's {target[0]} backend")
    assert res.returncode == 0, res.stderr


def test_modular_term_and_u64_conversion_against_the_model(tmp_path):
    """pzc_term_u64 and pzc_u64_to_s64, through a small driver, against unbounded ints."""
    import ctypes
    import random
    import subprocess

    src = tmp_path / "t.c"
    src.write_text('#include "pzc_fixed.h"\n'
                   "uint64_t t_term(int32_t a, int32_t b, uint32_t n) { return pzc_term_u64(a, b, n); }\n"
                   "int64_t t_conv(uint64_t v) { return pzc_u64_to_s64(v); }\n")
    lib = tmp_path / "t.so"
    subprocess.run(["gcc", *STRICT, "-O2", "-fPIC", "-shared", f"-I{HEADER.parent}", "-o", str(lib), str(src)], check=True)
    c = ctypes.CDLL(str(lib))
    c.t_term.argtypes, c.t_term.restype = [ctypes.c_int32, ctypes.c_int32, ctypes.c_uint32], ctypes.c_uint64
    c.t_conv.argtypes, c.t_conv.restype = [ctypes.c_uint64], ctypes.c_int64
    rng = random.Random(5)
    extremes = [-2**31, -2**31 + 1, -1, 0, 1, 2**31 - 1]
    cases = [(a, b, n) for a in extremes for b in extremes for n in (0, 1, 2, 30, 31, 61, 62)]
    cases += [(rng.randint(-2**31, 2**31 - 1), rng.randint(-2**31, 2**31 - 1), rng.randint(0, 62)) for _ in range(20000)]
    for a, b, n in cases:
        rounded = (2 * a * b + (1 << n)) // (1 << (n + 1)) if n > 0 else a * b  # floor(ab / 2^n + 1/2)
        assert c.t_term(a, b, n) == rounded + (1 << (62 - n)), (a, b, n)
    for v in [0, 1, 2**63 - 1, 2**63, 2**64 - 1] + [rng.randrange(2**64) for _ in range(1000)]:
        assert c.t_conv(v) == (v if v < 2**63 else v - 2**64)
