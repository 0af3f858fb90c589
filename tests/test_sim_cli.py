"""python -m sim openloop / record write what they promise."""
import subprocess
import sys
from pathlib import Path

import numpy as np

import design.records
from design.records import RecordError, read_record, write_record
from sim.plant.identification import record_arrays
from sim.plant.scenario import load_scenario
from tests.conftest import MINOR_LOOPS_RECORD

ROOT = Path(__file__).resolve().parents[1]


def run(*args):
    return subprocess.run([sys.executable, "-m", "sim", *args], capture_output=True, text=True, cwd=ROOT)


def test_openloop_writes_csv_and_figures(tmp_path):
    proc = run("openloop", "hysteresis_temperature", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    for name in ("26degC.csv", "55degC.csv", "hysteresis_loops.png", "timeseries.png"):
        assert (tmp_path / name).stat().st_size > 1000
    data = np.loadtxt(tmp_path / "55degC.csv", delimiter=",", skiprows=2)
    assert np.all(data[:, 2] == 55.0) and data[:, 3].max() > 10e-6


def test_record_round_trips_through_the_reader(tmp_path):
    out = tmp_path / "ident.csv"
    proc = run("record", "identification", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    rec = read_record(out)
    assert len(rec.time) == 100_000 and abs(rec.sample_time - 1e-4) < 1e-12
    assert rec.input.max() > 90 and 20e-6 < rec.output.max() < 35e-6
    # The writer promises the shortest repr, which reads back to the same double: bit for bit.
    written = record_arrays(load_scenario("identification"))
    assert not changed_columns(written, rec)


def changed_columns(written, rec) -> list[str]:
    """The columns whose values read back are not the doubles written."""
    return [name for name, w, r in zip(("time_s", "input_V", "displacement_m"), written, (rec.time, rec.input, rec.output))
            if not np.array_equal(w, r)]


def test_a_lossy_writer_fails_the_round_trip(tmp_path, monkeypatch):
    """Six significant digits instead of repr: close, but not the same doubles."""
    rng = np.random.default_rng(5)
    written = (np.arange(50) * 1e-4, rng.uniform(0, 100, 50), rng.uniform(0, 3e-5, 50))
    assert not changed_columns(written, read_record(write_record(tmp_path / "exact.csv", *written)))
    monkeypatch.setattr(design.records, "repr", lambda v: f"{v:.6g}", raising=False)
    lossy = read_record(write_record(tmp_path / "lossy.csv", *written))
    assert np.allclose(lossy.output, written[2], rtol=1e-5)
    assert changed_columns(written, lossy) == ["time_s", "input_V", "displacement_m"]


def test_reader_takes_the_measured_record_with_its_column_names():
    rec = read_record(MINOR_LOOPS_RECORD, output_column="sensor_V")
    assert len(rec.time) == 8027 and abs(rec.sample_time - 5e-3) < 1e-9
    assert rec.input.min() == 0.0 and rec.input.max() == 3.6
    assert -123.1 < rec.output.min() < -123.0 and -73.7 < rec.output.max() < -73.6


def test_reader_takes_the_external_record_beside_the_checkout(external_record):
    rec = read_record(external_record, output_column="sensor_V")
    assert len(rec.time) == 100_001 and abs(rec.sample_time - 1e-4) < 1e-9
    assert 0 < rec.input.min() < 0.1 and 5.9 < rec.input.max() < 6.1


def test_reader_errors_name_the_problem(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("# c\ntime_s,input_V,y\n0,1,2\n")
    for kwargs, message in [({}, "missing column(s) ['displacement_m']"),
                            ({"output_column": "y"}, "1 samples, at least 10")]:
        try:
            read_record(bad, **kwargs)
        except RecordError as err:
            assert message in str(err) and str(bad) in str(err)
        else:
            raise AssertionError("no error")
    bad.write_text("time_s,input_V,y\n" + "".join(f"{i},{'nan' if i == 3 else i},{i}\n" for i in range(20)))
    try:
        read_record(bad, output_column="y")
    except RecordError as err:
        assert "NaN or inf" in str(err)
    else:
        raise AssertionError("no error")
