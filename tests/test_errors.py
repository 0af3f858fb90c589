"""One error base: every error a user can cause is a PzcError, and the command lines catch
PzcError alone, so a bug (any other ValueError) still shows its traceback."""
import pytest

import codegen.__main__ as codegen_cli
import sim.__main__ as sim_cli
from codegen.generate import CodegenError
from design import cli as design_cli
from design.errors import DesignError, PzcError
from design.fixed_point import FixedPointError
from design.errors import DataError, ModelError
from design.pipeline import read_design
from design.records import RecordError, read_record
from design.spec import SpecError, load_spec
from sim.plant.scenario import ScenarioError, load_scenario


def test_every_error_class_derives_from_the_one_base():
    for cls in (SpecError, ScenarioError, RecordError, DataError, ModelError, DesignError, FixedPointError, CodegenError):
        assert issubclass(cls, PzcError) and issubclass(cls, ValueError), cls
    assert PzcError.__module__ == "design.errors"


@pytest.mark.parametrize("call, cls", [
    (lambda p: read_design(p), DesignError),
    (lambda p: load_spec(p), SpecError),
    (lambda p: load_scenario(p), ScenarioError),
    (lambda p: read_record(p), RecordError),
])
def test_bad_files_raise_their_own_error(tmp_path, call, cls):
    bad = tmp_path / "bad.json"
    bad.write_text("{ not valid")
    with pytest.raises(cls) as err:
        call(bad)
    assert str(bad) in str(err.value)


def test_the_command_lines_report_user_errors_and_let_bugs_through(monkeypatch, tmp_path, capsys):
    missing = str(tmp_path / "none.json")
    assert codegen_cli.main([missing, "-o", str(tmp_path)]) == 2
    assert "no such design file" in capsys.readouterr().err

    def bug(*args, **kwargs):
        raise ValueError("a bug, not a user error")

    monkeypatch.setattr(codegen_cli, "read_design", bug)
    with pytest.raises(ValueError, match="a bug"):
        codegen_cli.main([missing, "-o", str(tmp_path)])
    monkeypatch.setattr(sim_cli, "load_scenario", bug)
    with pytest.raises(ValueError, match="a bug"):
        sim_cli.main(["record", "identification", "--out", str(tmp_path / "r.csv")])
    monkeypatch.setattr(sim_cli, "load_spec", bug)
    with pytest.raises(ValueError, match="a bug"):
        sim_cli.main(["design", "default", "-o", str(tmp_path / "d.json")])
    monkeypatch.setattr(design_cli, "load_spec", bug)
    with pytest.raises(ValueError, match="a bug"):
        design_cli.main(["default", "--model", "m.json", "-o", str(tmp_path / "d.json")])
