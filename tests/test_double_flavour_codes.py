"""The double flavour against the Python float reference on one input stream: u to 1e-9
relative, and the DAC codes with no share allowed to differ without a stated reason (this
replaces an earlier check that let 0.1 % of the codes differ).

Both are double precision, but not the same operations: the C sums each dot's terms with the
real coefficients (x_app = (1/k) u, code = bias + c un), the Python law writes the equations
(x = u / k, code = ((in_offset + in_scale un) / gain - dac_min) / lsb), so the unrounded codes
differ by rounding: the u's agree to 1e-9 relative, and the compensator moves the code by at
most compensator_gain * |du| / k (its play states carrying the largest difference so far), plus
the compensator's own roundings, under 1e-9 codes (a code is below 2^16 and a double carries 53
bits: an ulp is 7e-12 codes; the normalised signals' ulps, 2e-16, times compensator_gain / 1e5
are of the same order). A code may then differ only where the Python's unrounded code lies
within that bound of a rounding boundary, or at the lower voltage limit, where the C clamps the
code (to code_min, inside the limits) and the Python the voltage (code 26214.4, rounded to
26214): tests/code_compare.py. On this stream neither happens: every code is equal.
"""
import numpy as np
import pytest

from design.laws import PidFloat, SmcFloat
from sim.loop.closed_loop import run_closed_loop
from sim.loop.firmware import FirmwareController
from sim.plant.scenario import load_scenario
from tests.code_compare import EXPLAINED, code_reason, float_code, running_code_bound

DOUBLE_ROUNDING_CODES = 1e-9


@pytest.mark.parametrize("law,float_cls", [("smc", SmcFloat), ("pid", PidFloat)])
def test_double_flavour_codes_equal_the_python_float_reference(default_design, firmware, law, float_cls):
    fp, k = default_design.fixed_point, default_design.stage.k
    scenario = load_scenario("table2").replace(run={"duration_s": 1.0})
    run = run_closed_loop(scenario, float_cls(default_design), progress=False)
    stream = list(zip(run["pos_code"].tolist(), run["force_code"].tolist(), run["xd"], run["vd"], run["ad"]))
    c_law, py_law = FirmwareController(default_design, law, "double", firmware), float_cls(default_design)
    c_law.reset(), py_law.reset()
    du, us, reasons, unexplained = 0.0, [], dict.fromkeys(EXPLAINED, 0), []
    for i, args in enumerate(stream):
        code_c, code_py = c_law.step(*args), py_law.step(*args)
        du = max(du, abs(c_law.u - py_law.u))
        us.append(py_law.u)
        bound = running_code_bound(fp, DOUBLE_ROUNDING_CODES, du / k)
        why, _ = code_reason(code_c, code_py, float_code(py_law, default_design), bound, fp.constants)
        if why in reasons:
            reasons[why] += 1
        else:
            unexplained.append(f"step {i}: {why}")
    print(f"{law}: max |du| = {du:.3g} N, codes: {reasons} (bound at the end {bound:.2g} codes)")
    assert du <= 1e-9 * np.max(np.abs(us))
    assert not unexplained, f"{len(unexplained)} codes differ without a reason: " + "; ".join(unexplained[:3])
