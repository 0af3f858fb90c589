"""One command line (issue 24): `piezo-fw COMMAND` over every main, the one output flag
(-o/--out), the one error line (`<command as invoked>: error: <message>`, status 2), and the
same controller names in `sim run` as in `sim campaign`."""
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from design import cli as design_cli
from design.pipeline import write_design
from sim import cli
from sim.experiments.campaign import parse_controllers
from sim.experiments.campaign_run import CONTROLLER_KINDS
from sim.experiments.run import CONTROLLER_NAMES
from tests.conftest import GENERATED, ROOT

# The commands that write nothing: every other one takes -o/--out.
READERS = ("check-model", "a2l-check", "spec-schema", "scenario-schema", "certificate")


def test_the_console_script_is_declared_and_its_help_lists_every_command():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"piezo-fw": "sim.cli:main"}
    script = Path(sys.executable).parent / "piezo-fw"  # installed beside the interpreter (make setup)
    done = subprocess.run([str(script), "--help"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    flat = " ".join(done.stdout.split())
    for name, (_, _, line) in cli.COMMANDS.items():
        assert re.search(rf"^    {re.escape(name)}\b", done.stdout, re.M), name
        assert f"{name} {' '.join(line.split())}" in flat, name


def test_every_main_of_the_project_is_a_command():
    mains = set()
    for package in ("design", "codegen", "sim"):
        for path in (ROOT / package).rglob("*.py"):
            if re.search(r"^def main\(", path.read_text(), re.M):
                mains.add(".".join(path.relative_to(ROOT).with_suffix("").parts))
    assert mains - {"sim.cli"} == {module for module, _, _ in cli.COMMANDS.values()}


@pytest.mark.parametrize("name", cli.COMMANDS)
def test_every_writer_takes_o_and_out(name, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main([name, "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    shown = {"spec-schema": "schema", "scenario-schema": "schema"}.get(name, name)
    assert out.startswith(f"usage: piezo-fw {shown} "), out
    assert not re.search(r"--output\b(?!-)|--shared", out), out
    if name in READERS:
        assert not re.search(r"--out\b", out), out
    else:
        assert "-o OUT, --out OUT" in out, out


def test_o_and_out_are_the_same_flag(tmp_path, default_design, capsys):
    design = write_design(default_design, tmp_path / "design.json")
    assert cli.main(["codegen", str(design), "-o", str(tmp_path / "a")]) == 0
    assert cli.main(["codegen", str(design), "--out", str(tmp_path / "b")]) == 0
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir()) and "pzc_controller.c" in names
    assert all((tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes() for n in names)


BAD = [
    (["design", "no-spec", "-o", "d.json"], "no-spec: no such spec file"),
    (["tune", "no-spec", "-o", "t.toml"], "no-spec: no such spec file"),
    (["identify", "none.csv", "-o", "m.json"], "none.csv: no such record file"),
    (["check-model", "none.json", "none.csv"], "none.json: cannot read the model"),
    (["codegen", "none.json", "-o", "c"], "none.json: no such design file"),
    (["a2l", "none.json", "--elf", "none.elf", "-o", "x.a2l"], "none.json: no such design file"),
    (["a2l-check", "none.a2l", "--elf", "none.elf", "--design", "none.json"], "none.a2l: cannot read"),
    (["run", "--design", "none.json", "--scenario", "table2", "--controller", "smc-float", "-o", "r"],
     "none.json: no such design file"),
    (["campaign", "robustness", "--design", "none.json", "-o", "c"], "none.json: no such design file"),
    (["report", "--design", "none.json", "--library", "none.so", "-o", "r"], "none.json"),
    (["verify", "--design", "none.json", "-o", "v"], "none.json: no such design file"),
]


@pytest.mark.parametrize("argv, message", BAD, ids=[argv[0] for argv, _ in BAD])
def test_bad_input_is_one_line_naming_the_command_and_status_2(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"piezo-fw {argv[0]}: error: ") and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert not any(tmp_path.iterdir())


def test_the_python_m_forms_and_argparse_give_the_same_line(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, cwd=tmp_path)

    for args, prog in ((("sim", "run", "--design", "none.json", "--scenario", "table2", "--controller", "smc-float", "-o", "r"),
                        "python -m sim run"),
                       (("design", "default", "--model", "none.json", "-o", "d.json"), "python -m design"),
                       (("codegen", "none.json", "-o", "c"), "python -m codegen"),
                       (("codegen.build", "none.c", "-o", "x.so"), "python -m codegen.build")):
        done = run(*args)
        assert done.returncode == 2 and done.stderr.startswith(f"{prog}: error: "), (args, done.stderr)
    done = run("sim", "run", "--design", "d.json")  # argparse's own usage error: the same prefix, status 2
    assert done.returncode == 2 and done.stderr.splitlines()[-1].startswith("python -m sim run: error: ")


def test_the_design_help_shows_the_main_form_and_the_subcommands(capsys):
    with pytest.raises(SystemExit):
        design_cli.main(["--help"])
    out = capsys.readouterr().out
    assert out.startswith("usage: python -m design SPEC --model MODEL.json -o DESIGN.json\n")
    assert "{identify,check-model,identify-dynamics,schema,certificate,tune-certified}" in out and "identify " in out


@pytest.fixture(scope="module")
def built(tmp_path_factory, default_design):
    """design.json of the default design, and the committed firmware compiled by `piezo-fw compile`."""
    folder = tmp_path_factory.mktemp("cli_build")
    design = write_design(default_design, folder / "design.json")
    sources = [str(GENERATED / name) for name in ("pzc_controller.c", "pzc_controller_f64.c", "pzc_controller_f32.c")]
    assert cli.main(["compile", "--out", str(folder / "libpzc.so"), "-I", str(GENERATED), *sources]) == 0
    scenario = folder / "short.toml"
    scenario.write_text(f'extends = "{ROOT / "sim/plant/scenarios/table2.toml"}"\n[run]\nduration_s = 0.8\n')
    return design, folder / "libpzc.so", scenario


def test_sim_run_and_campaign_share_one_list_of_controller_names(built):
    design, library, _ = built
    assert CONTROLLER_NAMES[:len(CONTROLLER_KINDS)] == CONTROLLER_KINDS and len(CONTROLLER_KINDS) == 8
    specs, _ = parse_controllers(",".join(CONTROLLER_KINDS), design, library)
    assert [f"{s.law}-{s.flavour}" for s in specs] == list(CONTROLLER_KINDS)


@pytest.mark.parametrize("controller", CONTROLLER_KINDS)
def test_sim_run_takes_every_campaign_controller(controller, built, tmp_path, capsys):
    design, library, scenario = built
    out = tmp_path / "out"
    assert cli.main(["run", "--design", str(design), "--scenario", str(scenario), "--controller", controller,
                     "--library", str(library), "-o", str(out), "--quiet"]) == 0, capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controller"] == controller and metrics["steps"] == 8000
    assert 0 < metrics["e_max_um"] < 5 and np.isfinite(metrics["rms_um"]), metrics


def test_a_library_named_without_a_folder_loads_from_the_current_one(firmware, tmp_path, monkeypatch):
    """`--library libpzc.so` in the folder that holds it (dlopen alone would search the library path)."""
    import shutil

    from sim.loop.firmware import Firmware

    shutil.copy(firmware.lib._name, tmp_path / "libpzc.so")
    monkeypatch.chdir(tmp_path)
    assert "fixed" in Firmware("libpzc.so").flavours
