import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
MEASURED_RECORD = SHARED / "data" / "piezo_loop_10Hz_10kHz.csv"


@pytest.fixture
def python():
    return sys.executable
