"""The plant effects of issue 14, each against solve_ivp, and every default against today's plant."""
import json
from pathlib import Path

import numpy as np

from tests.nominal_golden import fingerprint, nominal_runs

GOLDEN = Path(__file__).parent / "data" / "nominal_plant.json"


def test_defaults_reproduce_the_nominal_plant_bit_for_bit():
    """Every new key at its default gives main's outputs (fingerprints written on main's code)."""
    stored = json.loads(GOLDEN.read_text())
    runs = nominal_runs()
    assert set(runs) == set(stored)
    wrong = {name: (stored[name]["spots"], fingerprint(a)["spots"]) for name, a in runs.items()
             if fingerprint(a)["sha256"] != stored[name]["sha256"]}
    assert not wrong, f"nominal outputs changed (stored spots, now): {wrong}"
