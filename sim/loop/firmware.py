"""The compiled firmware (build/libpzc.so) through ctypes, as a closed-loop controller.

The library holds the flavours: `pzc_*` (fixed point: Q-format references in, integers out),
`pzc_f64_*` (double precision: SI in) and, when it was built with pzc_controller_f32.c,
`pzc_f32_*` (single precision: SI in, rounded to float32 at the call). The adapter converts the harness's SI references
with the design's formats (q = floor(value * 2^f + 1/2), saturated to the word) and reports
u, S and P_est back in SI units.
"""
from __future__ import annotations

import ctypes
import math
from pathlib import Path

from codegen.generate import SUFFIX
from design.errors import UsageError
from design.typed import Design, typed_design

DEFAULT_LIBRARY = Path(__file__).resolve().parents[2] / "build" / "libpzc.so"
# Flavour -> (C prefix, codegen's pzc{suffix}_*; ctypes type of the references, u, S and P_est).
FLAVOURS = {flavour: (f"pzc{SUFFIX[flavour]}", ref)
            for flavour, ref in (("fixed", ctypes.c_int32), ("double", ctypes.c_double), ("float", ctypes.c_float))}


def to_q(value: float, frac_bits: int, word_min: int, word_max: int) -> int:
    q = math.floor(value * 2.0**frac_bits + 0.5)
    return word_min if q < word_min else word_max if q > word_max else q


class Firmware:
    """Typed entry points of one library."""

    def __init__(self, path: str | Path = DEFAULT_LIBRARY):
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no firmware library (run `make firmware`)")
        # Resolved: dlopen looks a bare name ("libpzc.so") up on the library path, not here.
        self.lib = ctypes.CDLL(str(path.resolve()))
        # The float flavour is optional: libraries built from the fixed and double sources only lack it.
        self.flavours = tuple(f for f, (prefix, _) in FLAVOURS.items() if f != "float" or hasattr(self.lib, f"{prefix}_smc_step"))
        for prefix, ref in (FLAVOURS[f] for f in self.flavours):
            for law in ("smc", "pid"):
                step = getattr(self.lib, f"{prefix}_{law}_step")
                step.argtypes = [ctypes.c_void_p, ctypes.c_uint16, ctypes.c_uint16, ref, ref, ref]
                step.restype = ctypes.c_uint16
                getattr(self.lib, f"{prefix}_{law}_reset").argtypes = [ctypes.c_void_p]
                getattr(self.lib, f"{prefix}_{law}_init").argtypes = [ctypes.c_void_p]
                getattr(self.lib, f"{prefix}_{law}_state_bytes").restype = ctypes.c_uint32
            for name in ("smc_s", "smc_p_est", "smc_u", "pid_s", "pid_u"):
                fn = getattr(self.lib, f"{prefix}_{name}")
                fn.argtypes = [ctypes.c_void_p]
                fn.restype = ref
        for law in ("smc", "pid"):
            fn = getattr(self.lib, f"pzc_{law}_export_words")
            fn.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int32), ctypes.c_uint32]
            fn.restype = ctypes.c_uint32

    def state(self, law: str, flavour: str = "fixed"):
        """One controller state (`pzc_<law>_state_bytes` bytes), initialised by `pzc_<law>_init`:
        at rest and bound to the design's calibration block.

        Parameters
        ----------
        law : str
            "smc" or "pid".
        flavour : str
            "fixed", "double" (`pzc_f64_*`) or "float" (`pzc_f32_*`).

        Returns
        -------
        ctypes.Array of ctypes.c_char
            The state, ready to step (reset keeps its calibration block).
        """
        prefix = FLAVOURS[flavour][0]
        size = getattr(self.lib, f"{prefix}_{law}_state_bytes")()
        state = ctypes.create_string_buffer(size)
        getattr(self.lib, f"{prefix}_{law}_init")(state)
        return state


class FirmwareController:
    """Closed-loop adapter: law "smc" or "pid", flavour "fixed", "double" or "float" (float32).

    `design` is the typed `Design`, with its `fixed_point` section.
    """

    def __init__(self, design: Design, law: str, flavour: str = "fixed", library: Firmware | None = None):
        if law not in ("smc", "pid") or flavour not in FLAVOURS:
            raise UsageError(f"law must be smc or pid and flavour fixed, double or float, got {law!r}, {flavour!r}")
        self.fw = library or Firmware()
        if flavour not in self.fw.flavours:
            raise UsageError(f"the firmware library has no {flavour} flavour (build it with pzc_controller_f32.c)")
        self.law, self.flavour = law, flavour
        prefix = FLAVOURS[flavour][0]
        self._state = self.fw.state(law, flavour)
        self._ptr = ctypes.cast(self._state, ctypes.c_void_p)
        self._step = getattr(self.fw.lib, f"{prefix}_{law}_step")
        self._reset = getattr(self.fw.lib, f"{prefix}_{law}_reset")
        self.design = typed_design(design, fixed_point_required=True)  # the loop checks it against the scenario
        fp = self.design.fixed_point
        f = fp.formats
        self._word = (fp.word_min, fp.word_max)
        self._f_ref = (f["position"], f["velocity"], f["acceleration"])
        self._scale_force = 2.0 ** -f["force"]
        self._scale_s = 2.0 ** -(f["sliding"] if law == "smc" else f["integral"])
        self._words_fn = getattr(self.fw.lib, f"pzc_{law}_export_words")
        self._getters = [getattr(self.fw.lib, f"{prefix}_{law}_{n}") for n in ("u", "s")]
        self._p_est = getattr(self.fw.lib, f"{prefix}_smc_p_est")
        self.u = self.s = self.p_est = 0.0
        self.reset()

    def reset(self) -> None:
        """Reset the firmware state (`pzc_<law>_reset`)."""
        self._reset(self._ptr)

    def words(self) -> list[int]:
        """The fixed-point state words (docs/fixed-point.md order).

        Returns
        -------
        list of int
            The words, from `pzc_<law>_export_words` (the fixed flavour's state layout).
        """
        buf = (ctypes.c_int32 * 256)()
        n = self._words_fn(self._ptr, buf, 256)
        return list(buf[:n])

    def step(self, pos_code: int, force_code: int, xd: float, vd: float, ad: float) -> int:
        """One firmware step: the SI references converted to Q words (fixed flavour) or passed as is
        (double; float: rounded to float32 by ctypes).

        Parameters
        ----------
        pos_code : int
            Position ADC code.
        force_code : int
            Force ADC code.
        xd : float
            Reference position (m).
        vd : float
            Reference velocity (m/s).
        ad : float
            Reference acceleration (m/s^2).

        Returns
        -------
        int
            DAC code. Sets `u` (N), `s` (m/s for the SMC's S, m s for the PID's integral) and
            `p_est` (N; 0 for the PID).
        """
        if self.flavour == "fixed":
            lo, hi = self._word
            fx, fv, fa = self._f_ref
            code = self._step(self._ptr, pos_code, force_code, to_q(xd, fx, lo, hi), to_q(vd, fv, lo, hi), to_q(ad, fa, lo, hi))
        else:
            code = self._step(self._ptr, pos_code, force_code, xd, vd, ad)
        u, s = (g(self._ptr) for g in self._getters)
        p = self._p_est(self._ptr) if self.law == "smc" else 0
        if self.flavour == "fixed":
            u, s, p = u * self._scale_force, s * self._scale_s, p * self._scale_force
        self.u, self.s, self.p_est = u, s, p
        return code
