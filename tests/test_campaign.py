"""Monte Carlo campaigns (python -m sim campaign): strict campaign files, draws reproducible from
(seed, index), rows that do not depend on the number of workers, no run lost to a failing draw,
a killed worker or an interrupted client, and rows equal to a direct run of the same draw."""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.signal import cont2discrete, dlsim

from design.errors import CampaignError
from design.laws import PidFloat
from design.pipeline import read_design, write_design
from design.spec import load_spec
from sim.__main__ import main
from sim.experiments.campaign import TIMING_COLUMNS, parse_controllers, read_journal, run_campaign
from sim.experiments.campaign_file import (
    CAMPAIGN_DIR,
    draw_scenario,
    draw_values,
    key_seed,
    load_campaign,
    parse_distribution,
    write_draw,
)
from sim.experiments.campaign_run import ControllerSpec, divergence_reason, install, measure, sha256
from sim.loop.closed_loop import metrics, run_closed_loop, target_impedance_deflection
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import Firmware, FirmwareController
from sim.loop.firmware_replay import state_word_limits
from sim.plant.scenario import load_scenario
from sim.plant.signals import reference, sample_times
from tests.conftest import GENERATED, ROOT, compile_library

DURATION = 3.0  # s per run: above the metrics' 0.5 s settling time, short enough for a fast test
# A small campaign; `load.gap_um` = -1 puts the load cell below the stage's rest position (which
# the scenario's checks cannot know: it depends on the temperature's expansion and the force), so
# the draws that choose it fail (on the worker, as the plant is built).
CAMPAIGN = """\
base = "table2"
draws = 6
seed = 4

[vary."stage.mass_kg"]
distribution = "uniform"
low = 0.7
high = 1.3
relative = true

[vary."stage.damping_Ns_per_m"]
distribution = "log_uniform"
low = 0.5
high = 2.0
relative = true

[vary."temperature.values_C"]
distribution = "choice"
values = [[31.0, 45.0, 41.0], [25.0, 60.0, 60.0]]

[vary."load.gap_um"]
distribution = "choice"
values = [16.0, 16.0, -1.0]
"""


def good(tmp_path, text=CAMPAIGN, name="small.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def build(tmp_path_factory, default_design):
    """design.json of the default design and the committed firmware compiled, in a temporary folder."""
    folder = tmp_path_factory.mktemp("campaign_build")
    design = write_design(default_design, folder / "design.json")
    library = compile_library([GENERATED / "pzc_controller.c", GENERATED / "pzc_controller_f64.c"], folder / "libpzc.so")
    return design, library


@pytest.fixture(scope="module")
def campaign_file(tmp_path_factory):
    return good(tmp_path_factory.mktemp("campaign_file"))


def campaign(build, campaign_file, out, workers, **kw):
    design, library = build
    return run_campaign(campaign_file, design, library, "smc-fixed,pid-fixed", out, duration_s=DURATION,
                        workers=workers, progress=False, log=lambda line: None, **kw)


@pytest.fixture(scope="module")
def one_worker(build, campaign_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("one_worker")
    return out, campaign(build, campaign_file, out, 1)


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A Dask scheduler and two one-thread worker processes started apart from the campaign, as on a cluster."""
    folder = tmp_path_factory.mktemp("dask_cluster")
    scheduler_file = folder / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    quiet = {"cwd": ROOT, "env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--scheduler-file",
                               str(scheduler_file), "--port", "0", "--dashboard-address", ":0"], **quiet)]
    try:
        deadline = time.monotonic() + 60
        while not (scheduler_file.is_file() and scheduler_file.read_text().strip().endswith("}")):
            # the scheduler writes its file in more than one step: wait for a whole JSON object
            assert time.monotonic() < deadline and procs[0].poll() is None, "the Dask scheduler did not start"
            time.sleep(0.1)
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file",
                                       str(scheduler_file), "--nworkers", "2", "--nthreads", "1", "--no-dashboard"], **quiet))
        yield json.loads(scheduler_file.read_text())["address"]
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()


@pytest.fixture(scope="module")
def two_workers(build, campaign_file, tmp_path_factory, dask_cluster):
    """The campaign on the external cluster's two workers, its address from DASK_SCHEDULER_ADDRESS."""
    out = tmp_path_factory.mktemp("two_workers")
    before = os.environ.get("DASK_SCHEDULER_ADDRESS")
    os.environ["DASK_SCHEDULER_ADDRESS"] = dask_cluster
    try:
        return out, campaign(build, campaign_file, out, 2)  # 2: wait for both workers
    finally:
        if before is None:
            del os.environ["DASK_SCHEDULER_ADDRESS"]
        else:
            os.environ["DASK_SCHEDULER_ADDRESS"] = before


# ---- campaign files ---------------------------------------------------------------------------

BAD = {  # case -> (change to the good file, key the message names)
    "unknown top-level key": (("seed = 4", "seed = 4\nsead = 4"), "'sead'"),
    "unknown scenario key": (('"stage.mass_kg"', '"stage.mass_kgg"'), 'vary."stage.mass_kgg"'),
    "unknown distribution key": (("low = 0.7", "lo = 0.7"), 'vary."stage.mass_kg".lo'),
    "unknown distribution": (('"log_uniform"', '"lognormal"'), 'vary."stage.damping_Ns_per_m".distribution'),
    "outside physical limits": (("low = 0.7", "low = -0.2"), 'vary."stage.mass_kg"'),
    "loop width above 50 %": (("[vary.\"stage.mass_kg\"]", ("[vary.\"hysteresis.loop_width_pct\"]\ndistribution = \"uniform\"\n"
                                                            "low = 10.0\nhigh = 60.0\n\n[vary.\"stage.mass_kg\"]")),
                              'vary."hysteresis.loop_width_pct"'),
    "negative log_uniform": (("low = 0.5", "low = -0.5"), 'vary."stage.damping_Ns_per_m".low'),
    "empty range": (("high = 1.3", "high = 0.7"), 'vary."stage.mass_kg"'),
    "empty choice": (("values = [16.0, 16.0, -1.0]", "values = []"), 'vary."load.gap_um".values'),
    "profile of the wrong length": (("[25.0, 60.0, 60.0]", "[25.0, 60.0]"), 'vary."temperature.values_C"'),
    "wrong type": (("draws = 6", "draws = \"six\""), "'draws'"),
    "key not in quotes": (('[vary."stage.mass_kg"]', "[vary.stage.mass_kg]"), 'vary."stage"'),
    "relative on a list": (("values = [[31.0", "relative = true\nvalues = [[31.0"), 'vary."temperature.values_C"'),
}


@pytest.mark.parametrize("case", BAD)
def test_a_bad_campaign_file_is_one_clear_line_naming_file_and_key(tmp_path, capsys, case):
    (old, new), key = BAD[case]
    assert old in CAMPAIGN
    path = good(tmp_path, CAMPAIGN.replace(old, new, 1), "bad.toml")
    with pytest.raises(CampaignError):
        load_campaign(path)
    rc = main(["campaign", str(path), "--design", "no-design.json", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("python -m sim campaign: error: ") and "Traceback" not in err, err
    assert str(path) in err and key in err, err
    assert not (tmp_path / "out").exists()


def test_the_command_line_exits_2_without_a_traceback(tmp_path):
    path = good(tmp_path, CAMPAIGN.replace("low = 0.7", "low = -0.2"), "bad.toml")
    done = subprocess.run([sys.executable, "-m", "sim", "campaign", str(path), "--design", "d.json",
                           "--out", str(tmp_path / "out")], cwd=ROOT, capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert f"{path}: 'vary.\"stage.mass_kg\"'" in done.stderr and "must be > 0" in done.stderr


def test_a_design_for_another_sample_time_is_an_error_before_any_run(tmp_path, capsys, build):
    """Issue 26: a 100 us design on a campaign whose base scenario runs at 50 us stops, status 2."""
    design, library = build
    fast = tmp_path / "fast.toml"
    fast.write_text('extends = "table2"\n[run]\nsample_time_s = 5e-5\n')
    assert 'base = "table2"' in CAMPAIGN
    path = good(tmp_path, CAMPAIGN.replace('base = "table2"', f'base = "{fast}"'))
    rc = main(["campaign", str(path), "--design", str(design), "--library", str(library), "--controllers", "smc-fixed,pid-float",
               "--out", str(tmp_path / "out"), "--duration", str(DURATION)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert err.startswith("python -m sim campaign: error: the design and scenario 'table2-draw00000' disagree: sample time: "
                          "design 0.0001 s, scenario run.sample_time_s = 5e-05 s. A design runs only at"), err
    assert not (tmp_path / "out").exists()


def test_bad_controllers_and_durations_are_usage_errors(tmp_path, capsys, build):
    design, library = build
    path = good(tmp_path)
    for extra, words in ((["--controllers", "smc-fixed,lqr-fixed"], "unknown controller 'lqr-fixed'"),
                         (["--controllers", "smc-fixed,smc-fixed"], "given twice"),
                         (["--controllers", "pid-fixed", "--duration", "0.5"], "--duration must exceed"),
                         (["--controllers", "b=pid-fixed@" + str(tmp_path / "none.json")], "no such design file")):
        rc = main(["campaign", str(path), "--design", str(design), "--library", str(library),
                   "--out", str(tmp_path / "out"), *extra])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and words in err, (extra, err)


def test_controllers_of_another_design_are_named_with_their_library(build):
    design, library = build
    specs, payload = parse_controllers(f"smc-fixed,pid2=pid-fixed@{design},{library},pid-float", design, library)
    assert [(s.name, s.law, s.flavour) for s in specs] == [("smc-fixed", "smc", "fixed"), ("pid2", "pid", "fixed"),
                                                           ("pid-float", "pid", "float")]
    assert specs[1].library_path == str(library) and specs[2].library_sha is None
    assert set(payload) == {specs[0].design_sha, specs[0].library_sha}  # the same files, shipped once


def test_the_default_campaign_varies_what_the_issue_asks():
    c = load_campaign("robustness")
    assert c.base == load_scenario("table2") and c.draws == 256
    ranges = {k: (v.distribution, v.low, v.high, v.relative) for k, v in c.vary.items() if v.distribution != "choice"}
    assert ranges == {"stage.mass_kg": ("uniform", 0.7, 1.3, True),
                      "stage.damping_Ns_per_m": ("log_uniform", 0.1, 2.0, True),
                      "stage.stiffness_N_per_m": ("uniform", 0.8, 1.2, True),
                      "hysteresis.stroke_um": ("uniform", 0.8, 1.2, True),
                      "hysteresis.loop_width_pct": ("uniform", 0.7, 1.3, True),
                      "load.stiffness_N_per_m": ("log_uniform", 0.3, 3.0, True),
                      "signal_chain.dac_delay_samples": ("uniform", 0.0, 1.0, False),
                      "signal_chain.amplifier_bandwidth_Hz": ("log_uniform", 1000.0, 10000.0, False),
                      "second_mode.frequency_Hz": ("uniform", 1500.0, 4000.0, False),
                      "second_mode.damping_ratio": ("uniform", 0.01, 0.05, False),
                      "second_mode.modal_gain": ("uniform", 0.0, 0.05, False),
                      "run.seed": ("uniform", 0, 1000000, False),
                      "reference.offset_um": ("uniform", 9.5, 10.5, False),
                      "reference.amplitude_um": ("uniform", 6.5, 7.5, False),
                      "reference.frequency_Hz": ("log_uniform", 0.5, 2.0, False),
                      "load.motion_amplitude_um": ("uniform", 0.0, 1.0, False),
                      "load.motion_frequency_Hz": ("log_uniform", 0.1, 3.0, False),
                      "load.motion_rate_um_per_s": ("uniform", -0.02, 0.02, False),
                      "disturbance.amplitude_N": ("uniform", 0.0, 0.1, False),
                      "disturbance.step_time_s": ("uniform", 0.5, 40.0, False),
                      "disturbance.frequency_Hz": ("log_uniform", 1.0, 50.0, False)}
    profiles = c.vary["temperature.values_C"].values
    assert len(profiles) > 3 and all(25.0 <= t <= 60.0 for p in profiles for t in p)
    assert (25.0, 60.0, 60.0) in profiles and "temperature.times_s" not in c.vary
    assert c.vary["hysteresis.family"].values == ("pi", "bouc_wen")
    # issue 25 step 6: the noise, P(t) and the moving load are drawn too
    assert c.vary["reference.kind"].values == ("sine", "triangle")
    assert c.vary["load.motion"].values == ("fixed", "sine", "ramp")
    assert c.vary["disturbance.kind"].values == ("none", "step", "sine", "noise")
    spec = load_spec("default").stage
    for kind in ("sine", "triangle"):  # the reference stays in the spec's working range at every end
        for offset in (9.5, 10.5):
            for amplitude in (6.5, 7.5):
                s = c.base.replace(reference={"kind": kind, "offset_um": offset, "amplitude_um": amplitude},
                                   run={"duration_s": 2.0})
                xd = reference(s, sample_times(s))[0] * 1e6
                assert spec.working_min_um - 1e-9 <= xd.min() and xd.max() <= spec.working_max_um + 1e-9
                assert xd.max() >= c.base.load.gap_um - 1e-9  # the top reaches the load cell's gap
    seeds = {draw_values(c, i)["run.seed"] for i in range(16)}
    assert len(seeds) == 16


# ---- draws ------------------------------------------------------------------------------------

def test_a_draw_depends_on_seed_and_index_alone(tmp_path):
    c = load_campaign(good(tmp_path))
    forward = [draw_values(c, i) for i in range(40)]
    assert [draw_values(c, i) for i in reversed(range(40))] == forward[::-1]
    assert draw_values(load_campaign(good(tmp_path, CAMPAIGN.replace("draws = 6", "draws = 900"), "more.toml")), 17) == forward[17]
    assert draw_values(load_campaign(good(tmp_path, CAMPAIGN.replace("seed = 4", "seed = 5"), "seed5.toml")), 17) != forward[17]
    # Draw i is child i of SeedSequence(seed).spawn, each key that child's child crc32(key).
    child = np.random.SeedSequence(4).spawn(18)[17]
    ss = key_seed(4, 17, "stage.mass_kg")
    assert ss.spawn_key == child.spawn_key + (zlib.crc32(b"stage.mass_kg"),) and ss.entropy == child.entropy
    rng = np.random.default_rng(ss)
    assert forward[17]["stage.mass_kg"] == 2.17 * (0.7 + 0.6 * rng.random())
    # Removing a varied key leaves the other keys' values of every draw as they were.
    fewer = CAMPAIGN[:CAMPAIGN.index('[vary."stage.damping_Ns_per_m"]')] + CAMPAIGN[CAMPAIGN.index('[vary."temperature.values_C"]'):]
    c2 = load_campaign(good(tmp_path, fewer, "fewer.toml"))
    assert all({k: v for k, v in forward[i].items() if k != "stage.damping_Ns_per_m"} == draw_values(c2, i) for i in range(40))


def test_draws_stay_in_their_ranges_and_choices_are_all_reached(tmp_path):
    text = CAMPAIGN + '\n[vary."hysteresis.play_operators"]\ndistribution = "uniform"\nlow = 8\nhigh = 10\n' \
                      '\n[vary."stage.stiffness_N_per_m"]\ndistribution = "clipped_normal"\nmean = 3e5\nsd = 1e5\nlow = 2.5e5\nhigh = 3.5e5\n'
    c = load_campaign(good(tmp_path, text))
    values = [draw_values(c, i) for i in range(300)]
    mass = np.array([v["stage.mass_kg"] for v in values])
    damping = np.array([v["stage.damping_Ns_per_m"] for v in values])
    stiffness = np.array([v["stage.stiffness_N_per_m"] for v in values])
    assert mass.min() >= 0.7 * 2.17 and mass.max() <= 1.3 * 2.17 and mass.std() > 0.3
    assert damping.min() >= 0.5 * 1078 and damping.max() <= 2.0 * 1078
    assert np.median(damping) == pytest.approx(1078, rel=0.15)  # log-uniform: the median is the geometric mean
    assert stiffness.min() == 2.5e5 and stiffness.max() == 3.5e5  # clipped at the bounds
    assert {v["hysteresis.play_operators"] for v in values} == {8, 9, 10}
    assert all(isinstance(v["hysteresis.play_operators"], int) for v in values)
    assert {v["temperature.values_C"] for v in values} == {(31.0, 45.0, 41.0), (25.0, 60.0, 60.0)}


def test_every_draw_of_the_default_campaign_loads_back_from_its_file(tmp_path):
    c = load_campaign("robustness")
    for i in range(0, 256, 13):
        scenario = draw_scenario(c, i, 2.0)
        path = write_draw(c, i, scenario, tmp_path / f"draw-{i}.toml")
        assert load_scenario(path) == scenario and scenario.run.duration_s == 2.0
        for key, value in draw_values(c, i).items():
            section, name = key.split(".")
            assert getattr(getattr(scenario, section), name) == value


def test_divergence_is_a_non_finite_signal_or_an_error_beyond_the_limit():
    run = {name: np.zeros(10) for name in ("position", "velocity", "contact_force", "volts", "u", "s", "p_est")}
    assert divergence_reason(run, 9.9, 10.0) == ""
    assert "above the limit 10 um" in divergence_reason(run, 10.5, 10.0)
    assert divergence_reason(run, float("nan"), 10.0) != ""
    run["u"][3] = np.inf
    assert divergence_reason(run, 1.0, 10.0) == "non-finite u"


# ---- running: workers, failures, resume, killed workers ---------------------------------------

def table(out):
    """results.parquet without the runs' CPU times (they depend on the machine's load, not the draw)."""
    return pq.read_table(Path(out) / "results.parquet").drop_columns(list(TIMING_COLUMNS))


def test_one_worker_and_two_on_another_scheduler_give_the_same_table(one_worker, two_workers, dask_cluster):
    """An embedded cluster of one worker, and an existing scheduler (DASK_SCHEDULER_ADDRESS) with two."""
    assert two_workers[1]["cluster"].startswith(f"the Dask scheduler at {dask_cluster}")
    assert one_worker[1]["cluster"].startswith("an embedded LocalCluster of 1 worker")
    a, b = table(one_worker[0]), table(two_workers[0])
    assert a.num_rows == 12 and a.equals(b)
    assert a.column("draw").to_pylist() == [i for i in range(6) for _ in range(2)]
    assert a.column("controller").to_pylist() == ["smc-fixed", "pid-fixed"] * 6
    workers = {r["worker"] for r in read_journal(two_workers[0] / "rows.jsonl").values()}
    assert len(workers) == 2  # both workers ran draws


def failing_draws(campaign_file, n):
    c = load_campaign(campaign_file)
    return {i for i in range(n) if draw_values(c, i)["load.gap_um"] == -1.0}


def test_a_draw_that_raises_is_a_failed_row_with_its_error(one_worker, campaign_file):
    out, summary = one_worker
    rows = table(out).to_pylist()
    failed = [r for r in rows if r["status"] == "failed"]
    bad = failing_draws(campaign_file, 6)
    assert bad and len(bad) < 6  # this seed makes some draws fail, not all
    assert {r["draw"] for r in failed} == bad and len(failed) == 2 * len(bad)
    assert all(r["error"].startswith("ScenarioError:") and "inside the load-cell gap" in r["error"] for r in failed)
    assert all(r["e_max_um"] is None and r["clamped_steps"] is None and r["diverged"] is None for r in failed)
    assert all(r["error"] is None and r["e_max_um"] > 0 for r in rows if r["status"] == "ok")
    for name in ("smc-fixed", "pid-fixed"):
        s = summary["per_controller"][name]
        assert s["failed"] == len(bad) and s["ok"] == 6 - len(bad) and s["missing"] == 0
        assert {d["draw"] for d in s["failed_draws"]} == bad
        assert set(s["metrics"]) >= {"e_max_um", "rms_um", "clamped_steps"}
        worst = s["worst"]
        assert (out / worst["scenario"]).is_file() and worst["draw"] not in bad
    saved = json.loads((out / "summary.json").read_text())
    assert saved["per_controller"]["smc-fixed"]["metrics"]["e_max_um"]["p95"] == summary["per_controller"]["smc-fixed"]["metrics"]["e_max_um"]["p95"]
    assert {p.name for p in (out / "figures").iterdir()} >= {"cdf_e_max_um.png", "e_max_um_vs_parameters.png"}


def test_the_rows_are_what_a_direct_run_of_the_draw_file_gives(two_workers, build, campaign_file):
    out = two_workers[0]
    design = read_design(build[0])
    firmware = Firmware(build[1])
    rows = {(r["draw"], r["controller"]): r for r in table(out).to_pylist()}
    c = load_campaign(campaign_file)
    draw = next(i for i in range(6) if rows[(i, "smc-fixed")]["status"] == "ok")
    scenario = load_scenario(out / "draws" / f"draw-{draw:05d}.toml")
    assert scenario == draw_scenario(c, draw, DURATION)
    for name, law in (("smc-fixed", "smc"), ("pid-fixed", "pid")):
        row = rows[(draw, name)]
        run = run_firmware_loop(scenario, FirmwareController(design, law, "fixed", firmware))
        for key, value in metrics(run, design).items():
            if key in row:
                assert row[key] == value, (name, key)
        assert row["steps"] == len(run["time"]) == round(DURATION / 1e-4)
        if law == "smc":
            assert row["max_abs_s_over_phi"] == np.max(np.abs(run["s"])) / design.smc.phi
            assert row["max_abs_p_est_N"] == np.max(np.abs(run["p_est"]))
        else:
            assert row["max_abs_s_over_phi"] is None and row["max_abs_p_est_N"] is None  # the PID has no S, no P_est
        # The clamp count, from the state words read step by step through the Python adapter.
        fw = FirmwareController(design, law, "fixed", firmware)
        fw.reset()
        clamped = 0
        _, low, high = state_word_limits(design, law, len(fw.words()))
        for k in range(len(run["time"])):
            assert fw.step(int(run["pos_code"][k]), int(run["force_code"][k]), run["xd"][k], run["vd"][k], run["ad"][k]) == run["dac_code"][k]
            words = np.array(fw.words())
            clamped += bool(np.any((words[1:] <= low[1:]) | (words[1:] >= high[1:])))
        assert row["clamped_steps"] == clamped
        assert row["diverged"] == (row["e_max_um"] > 10.0)
        for key, value in draw_values(c, draw).items():
            assert row[key] == (list(value) if isinstance(value, tuple) else value)


def test_a_rerun_resumes_from_the_journal_and_runs_only_what_is_missing(one_worker, build, campaign_file, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(one_worker[0], out)
    (out / "results.parquet").unlink()
    lines = (out / "rows.jsonl").read_text().splitlines(keepends=True)
    (out / "rows.jsonl").write_text("".join(lines[:5]) + lines[5][:40])  # the client stopped while writing row 6
    log = []
    run_campaign(campaign_file, *build, "smc-fixed,pid-fixed", out, duration_s=DURATION, workers=1, progress=False, log=log.append)
    assert "5 runs stored" in log[0] and "7 to run" in log[0]
    assert table(out).equals(table(one_worker[0]))
    assert len((out / "rows.jsonl").read_text().splitlines()) == 12
    # Everything stored: nothing runs, no cluster starts; more draws run only the new ones.
    log.clear()
    run_campaign(campaign_file, *build, "smc-fixed,pid-fixed", out, duration_s=DURATION, progress=False, log=log.append)
    assert "0 to run" in log[0] and not any("LocalCluster" in line for line in log)
    # Another campaign or run length in the same folder is refused, naming the folder.
    other = good(tmp_path, CAMPAIGN.replace("seed = 4", "seed = 6"), "other.toml")
    with pytest.raises(CampaignError, match="holds runs of another campaign"):
        run_campaign(other, *build, "smc-fixed", out, duration_s=DURATION, progress=False, log=log.append)
    with pytest.raises(CampaignError, match="holds runs of 3.0 s"):
        run_campaign(campaign_file, *build, "smc-fixed", out, duration_s=4.0, progress=False, log=log.append)


def test_a_killed_worker_loses_no_run(build, campaign_file, tmp_path, one_worker):
    """Kill a worker process while the campaign runs: Dask runs its draws again elsewhere."""
    design, library = build
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "sim", "campaign", str(campaign_file), "--design", str(design), "--library", str(library),
           "--controllers", "smc-fixed,pid-fixed", "--out", str(out), "--draws", "24", "--duration", str(DURATION),
           "--workers", "2", "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = out / "rows.jsonl"
    try:
        deadline = time.monotonic() + 120
        while not (journal.is_file() and journal.read_text().count("\n") >= 1):
            assert proc.poll() is None and time.monotonic() < deadline, "the campaign ended before a row was stored"
            time.sleep(0.05)
        row = json.loads(journal.read_text().splitlines()[0])
        victim = int(row["worker"].rsplit(":", 1)[1])
        done_at_kill = journal.read_text().count("\n")
        os.kill(victim, signal.SIGKILL)
        _, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr[-3000:]
    assert done_at_kill < 48, "the kill came after the last run"
    rows = table(out).to_pylist()
    assert len(rows) == 48 and {(r["draw"], r["controller"]) for r in rows} == {(i, c) for i in range(24) for c in ("smc-fixed", "pid-fixed")}
    failed = {r["draw"] for r in rows if r["status"] == "failed"}
    assert failed == failing_draws(campaign_file, 24)  # only the draws whose plant cannot be built
    assert all(r["error"].startswith("ScenarioError:") for r in rows if r["status"] == "failed")
    # The draws the two campaigns share are the same rows.
    assert table(out).slice(0, 12).equals(table(one_worker[0]))


def test_the_compiled_target_impedance_deflection_is_dlsims():
    """metrics' impedance deflection runs compiled (dlsim's Python loop was most of a campaign run's time)."""
    rng = np.random.default_rng(0)
    force = np.where(rng.random(20_000) < 0.3, rng.uniform(0, 0.3, 20_000), 0.0)
    run = {"time": np.arange(20_000) * 1e-4, "contact_force": force}
    mb, bb, kb = 0.05, 100.0, 1e5
    a = np.array([[0.0, 1.0], [-kb / mb, -bb / mb]])
    system = cont2discrete((a, np.array([[0.0], [-1.0 / mb]]), np.array([[1.0, 0.0]]), np.zeros((1, 1))), 1e-4, method="zoh")
    _, expected, _ = dlsim((*system[:4], 1e-4), force)
    got = target_impedance_deflection(run, mb, bb, kb)
    assert np.max(np.abs(got - np.squeeze(expected))) <= 1e-12 * np.max(np.abs(expected))


@pytest.mark.parametrize("flavour", ["fixed", "float"])
def test_a_run_stops_at_the_divergence_limit_and_is_the_full_runs_prefix(build, flavour):
    """With a limit every run exceeds (0.01 um: the noise alone reaches it), the loop stops at the
    first sample after the settling time beyond it; the signals up to there are the full run's,
    bit for bit, and that sample is the full run's first one beyond the limit. The firmware in
    the compiled loop and the Python float law in the harness stop alike."""
    design = read_design(build[0])
    firmware = Firmware(build[1])
    if flavour == "fixed":
        def run(scenario, **stop):
            return run_firmware_loop(scenario, FirmwareController(design, "pid", "fixed", firmware), **stop)
    else:
        def run(scenario, **stop):
            return run_closed_loop(scenario, PidFloat(design), progress=False, **stop)
    scenario = load_scenario("table2").replace(run={"duration_s": 1.0})
    full = run(scenario)
    cut = run(scenario, stop_beyond_m=1e-8, settle_s=0.5)
    beyond = np.flatnonzero((full["time"] >= 0.5) & (np.abs(full["position"] - full["xd"]) > 1e-8))
    assert beyond.size and len(cut["time"]) == beyond[0] + 1 < len(full["time"])
    assert set(cut) == set(full)
    for name, values in cut.items():
        assert np.array_equal(values, full[name][:len(values)]), name
    untouched = run(scenario, stop_beyond_m=1.0)
    assert all(np.array_equal(untouched[k], full[k]) for k in full)


def test_a_float_row_stops_at_the_limit_and_says_so_as_a_fixed_row_does(build):
    """A campaign row of the float law and of the firmware, both with a 0.01 um limit: diverged,
    stopped at the first sample beyond it, and the same words in `divergence`."""
    install({sha256(build[0].read_bytes()): build[0].read_bytes(), sha256(build[1].read_bytes()): build[1].read_bytes()})
    scenario = load_scenario("table2").replace(run={"duration_s": 1.0})
    rows = {}
    for flavour in ("fixed", "float"):
        library = None if flavour == "float" else sha256(build[1].read_bytes())
        spec = ControllerSpec(f"pid-{flavour}", "pid", flavour, sha256(build[0].read_bytes()), library, str(build[0]),
                              None if library is None else str(build[1]))
        rows[flavour] = measure(spec, scenario, 0.01)
    for flavour, row in rows.items():
        assert row["diverged"] and row["steps"] < round(1.0 / 1e-4), flavour
        assert re.fullmatch(r"\|x - xd\| reaches [0-9.]+ um, above the limit 0.01 um; run stopped there, at t = 0\.5\d+ s",
                            row["divergence"]), row["divergence"]
        assert 0.01 < row["e_max_um"] < 1.0
    assert measure(ControllerSpec("pid-float", "pid", "float", sha256(build[0].read_bytes()), None, str(build[0]), None),
                   scenario, 10.0)["steps"] == round(1.0 / 1e-4)
