"""`python -m sim campaign`: a Monte Carlo robustness campaign over plant uncertainty, on Dask distributed.

    python -m sim campaign robustness --design build/design.json --library build/libpzc.so \\
        --controllers smc-fixed,pid-fixed --out build/campaign [--draws N] [--duration S] \\
        [--scheduler tcp://HOST:PORT] [--workers N]

Each draw of the campaign file (`sim.experiments.campaign_file`) is run with each controller, one
Dask task per (draw, controller): by default on an embedded LocalCluster (one worker process per
core, one thread each), or on the cluster at --scheduler or DASK_SCHEDULER_ADDRESS. The designs
and firmware libraries travel from the client to the workers as bytes (`campaign_run`).

The output folder holds:

- `draws/draw-NNNNN.toml`: each draw's complete scenario (`load_scenario` gives it back equal);
- `rows.jsonl`: the journal, one line per finished run, appended as runs finish;
- `results.parquet`: one row per (draw, controller), in draw then controller order: the drawn
  parameters (one column per varied key), status and error, the divergence flag, every metric,
  and the run's CPU time and steps per CPU second;
- `summary.json`: per controller, p50/p95/p99/max (and the draw of the max) of each metric, the
  diverged and failed fractions, the worst draw and its scenario file; over all runs and per
  controller, the CPU time per step's median and max and their ratio (`cost_per_step`);
- `campaign.json`: what the rows depend on (the campaign's fingerprint, the run length, each
  controller's design and library by sha256), checked when the folder is used again;
- `figures/`: a CDF per metric (one line per controller), the worst-draw metric against each
  varied parameter.

No run is lost: a run that raises is a failed row with its error; a task whose worker dies is
run again by Dask on another worker (a task that takes down three workers is a failed row,
`KilledWorker`); rerunning with the same --out skips the runs in the journal (--retry-failed
runs the failed ones again). The rows depend on (seed, draw, controller) only, never on the
number of workers or on which one ran them, except the run's CPU time in results.parquet's
`TIMING_COLUMNS`.
"""
from __future__ import annotations

import json
import logging
import math
import os
import re
import time
import uuid
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from distributed import Client, LocalCluster, as_completed
from tqdm import tqdm

from design.errors import CampaignError, UsageError
from design.pipeline import read_design
from sim.experiments.campaign_figures import campaign_figures
from sim.experiments.campaign_file import Campaign, draw_scenario, draw_values, load_campaign, write_draw
from sim.experiments.campaign_run import (
    CONTROLLER_KINDS,
    METRICS,
    SETTLE_S,
    UNITS,
    ControllerSpec,
    FirmwarePlugin,
    run_row,
    sha256,
)
from sim.loop.closed_loop import check_design_scenario
from sim.loop.firmware import Firmware

# How long each run took: the one part of a row that depends on the machine and its load.
TIMING_COLUMNS = ("cpu_s", "steps_per_cpu_s")
RESULTS, SUMMARY, JOURNAL, META, DRAWS, FIGURES = "results.parquet", "summary.json", "rows.jsonl", "campaign.json", "draws", "figures"
WORST_METRIC = "e_max_um"
NAME = re.compile(r"^[A-Za-z0-9_.+-]+$")


def parse_controllers(text: str, design: str | Path, library: str | Path | None) -> tuple[list[ControllerSpec], dict[str, bytes]]:
    """Controllers from `--controllers`: law-flavour names, or NAME=law-flavour@DESIGN.json,LIBRARY.so.

    Parameters
    ----------
    text : str
        Comma-separated entries: "smc-fixed", "pid-float", or "pid2=pid-fixed@other/design.json,other/libpzc.so"
        (a controller of another design; the library may be left out for a float flavour).
    design : str or Path
        The design of the plain entries (design.json).
    library : str or Path or None
        The firmware library of the plain entries (needed by the fixed and double flavours).

    Returns
    -------
    specs : list of ControllerSpec
        In the order given.
    payload : dict of str to bytes
        sha256 -> the bytes of each design and library named, to ship to the workers.
    """
    tokens = [t.strip() for t in text.split(",")]
    kinds = set(CONTROLLER_KINDS)
    specs, payload, i = [], {}, 0
    while i < len(tokens):
        token = tokens[i]
        i += 1
        name, eq, rest = token.partition("=")
        if not eq:
            name, rest = token, token
        kind, at, other_design = rest.partition("@")
        design_path, library_path = (other_design, None) if at else (str(design), library)
        if at and i < len(tokens) and "=" not in tokens[i] and tokens[i] not in kinds:
            library_path, i = tokens[i], i + 1
        if not NAME.match(name or "-") or not name:
            raise UsageError(f"--controllers: {token!r} is not a controller name (letters, digits, _ . + -)")
        if kind not in kinds:
            raise UsageError(f"--controllers: unknown controller {kind!r} in {token!r}: choose law-flavour from "
                             f"{', '.join(sorted(kinds))}, or NAME=law-flavour@DESIGN.json,LIBRARY.so")
        if any(s.name == name for s in specs):
            raise UsageError(f"--controllers: the name {name!r} is given twice")
        law, flavour = kind.split("-")
        design_bytes = Path(design_path).read_bytes() if Path(design_path).is_file() else None
        read_design(design_path)  # a bad design stops here
        library_sha = None
        if flavour != "float":
            if library_path is None:
                raise UsageError(f"--controllers: {token!r} runs the C firmware: give --library, or "
                                 f"NAME={kind}@DESIGN.json,LIBRARY.so")
            Firmware(library_path)  # FileNotFoundError or a missing entry point stops here
            library_bytes = Path(library_path).read_bytes()
            library_sha = sha256(library_bytes)
            payload[library_sha] = library_bytes
        payload[sha256(design_bytes)] = design_bytes
        specs.append(ControllerSpec(name, law, flavour, sha256(design_bytes), library_sha, str(design_path),
                                    None if library_path is None else str(library_path)))
    return specs, payload


def run_campaign(campaign_file: str | Path, design: str | Path, library: str | Path | None, controllers: str,
                 out: str | Path, draws: int | None = None, duration_s: float | None = None,
                 scheduler: str | None = None, workers: int | None = None, progress: bool = True,
                 retry_failed: bool = False, log=print) -> dict:
    """Run (or resume) a campaign: every draw with every controller, on Dask; write the results.

    Parameters
    ----------
    campaign_file : str or Path
        Campaign TOML file, or a name in sim/campaigns/ ("robustness").
    design : str or Path
        design.json of the plain controller entries.
    library : str or Path or None
        Firmware library (build/libpzc.so) of the plain entries.
    controllers : str
        `--controllers` (see `parse_controllers`).
    out : str or Path
        Output folder; made if missing, resumed if it holds this campaign's runs.
    draws : int, optional
        Number of draws (default: the file's `draws`).
    duration_s : float, optional
        Run length (s) replacing the base scenario's; must exceed the metrics' 0.5 s settling time.
    scheduler : str, optional
        Address of a Dask scheduler (tcp://HOST:PORT); default DASK_SCHEDULER_ADDRESS, else an
        embedded LocalCluster.
    workers : int, optional
        Worker processes of the embedded cluster (default: one per core); with a scheduler, the
        number of workers to wait for.
    progress : bool
        Show the progress bar (draws done and failed) on stderr.
    retry_failed : bool
        Run the journal's failed runs again.
    log : callable
        Takes each message line (str).

    Returns
    -------
    dict
        summary.json's content.
    """
    campaign = load_campaign(campaign_file)
    n_draws = campaign.draws if draws is None else draws
    if n_draws < 1:
        raise CampaignError(f"{campaign.path}: --draws must be >= 1, got {n_draws}")
    duration = campaign.base.run.duration_s if duration_s is None else float(duration_s)
    if not (math.isfinite(duration) and duration > SETTLE_S + campaign.base.run.sample_time_s):
        raise CampaignError(f"{campaign.path}: --duration must exceed the metrics' settling time {SETTLE_S} s, got {duration}")
    specs, payload = parse_controllers(controllers, design, library)
    scenarios = {i: draw_scenario(campaign, i, duration) for i in range(n_draws)}
    for spec in specs:  # before any run: a design made for another Ts or other converters than a draw's stops here
        spec_design = read_design(spec.design_path)
        for scenario in scenarios.values():
            check_design_scenario(spec_design, scenario)
    out = Path(out)
    (out / DRAWS).mkdir(parents=True, exist_ok=True)
    meta = _claim(out, campaign, duration, specs)
    params = {i: draw_values(campaign, i) for i in range(n_draws)}
    for i, scenario in scenarios.items():
        write_draw(campaign, i, scenario, out / DRAWS / f"draw-{i:05d}.toml")
    stored = read_journal(out / JOURNAL)
    pending = [(i, s) for i in range(n_draws) for s in specs
               if (i, s.name) not in stored or (retry_failed and stored[(i, s.name)]["status"] == "failed")]
    log(f"campaign {campaign.path.name}: {n_draws} draws x {len(specs)} controllers, {duration:g} s each; "
        f"{len(specs) * n_draws - len(pending)} runs stored in {out}, {len(pending)} to run")
    start = time.perf_counter()
    cluster = "none (every run stored)"
    if pending:
        _drop_torn_tail(out / JOURNAL)
        with dask_client(scheduler, workers) as (client, cluster):
            log(f"  on {cluster}")
            for row in _run_pending(client, pending, scenarios, campaign, payload, progress):
                row.update(_row_context(row["draw"], params, campaign))
                with open(out / JOURNAL, "a") as journal:
                    journal.write(json.dumps(row) + "\n")
                stored[(row["draw"], row["controller"])] = row
    rows = [stored[(i, s.name)] for i in range(n_draws) for s in specs if (i, s.name) in stored]
    write_results(out / RESULTS, rows, campaign)
    summary = summarize(rows, specs, campaign, meta, n_draws)
    summary["wall_s"] = round(time.perf_counter() - start, 2)
    summary["cluster"] = cluster
    summary["figures"] = [str(p.relative_to(out)) for p in campaign_figures(rows, specs, campaign, out / FIGURES, WORST_METRIC)]
    (out / SUMMARY).write_text(json.dumps(summary, indent=2, allow_nan=False, default=_json_default) + "\n")
    log(summary_text(summary))
    return summary


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None):
    """A Dask client: of the scheduler at `scheduler` (or DASK_SCHEDULER_ADDRESS), else of an embedded LocalCluster.

    Parameters
    ----------
    scheduler : str, optional
        tcp://HOST:PORT of a running scheduler.
    workers : int, optional
        Embedded cluster: worker processes (default one per core, one thread each). Existing
        cluster: wait until it has this many workers.

    Yields
    ------
    client : distributed.Client
        The connected client (closed, and the embedded cluster shut down, on exit).
    where : str
        What it runs on, for the log and summary.json.
    """
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if address:
        try:
            client = Client(address, timeout="30s")
        except (OSError, TimeoutError) as err:
            raise CampaignError(f"cannot connect to the Dask scheduler at {address}: {err}") from None
        try:
            if workers:
                client.wait_for_workers(workers, timeout=300)
            yield client, f"the Dask scheduler at {address} ({len(client.scheduler_info()['workers'])} workers)"
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    # dashboard_address ":0": the scheduler's HTTP server on a free port (another cluster may hold 8787)
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.CRITICAL) as local, Client(local) as client:
        yield client, f"an embedded LocalCluster of {n} worker processes x 1 thread"


def _run_pending(client, pending, scenarios, campaign: Campaign, payload, progress: bool):
    """Submit the pending runs; yield each row as it finishes (a lost or failed task as a failed row)."""
    client.register_plugin(FirmwarePlugin(payload), name=f"pzc-campaign-{sha256(''.join(sorted(payload)).encode())[:12]}")
    token = uuid.uuid4().hex[:8]
    futures = {}
    for draw, spec in pending:
        future = client.submit(run_row, draw, spec, scenarios[draw], campaign.divergence_limit_um,
                               key=f"pzc-campaign-{token}-{draw}-{spec.name}", pure=False, retries=2)
        futures[future] = (draw, spec)
    left = {}
    for draw, _ in pending:
        left[draw] = left.get(draw, 0) + 1
    failed_draws = set()
    bar = tqdm(total=len(left), unit="draw", desc="campaign", disable=not progress, dynamic_ncols=True)
    bar.set_postfix(failed=0)
    try:
        for future in as_completed(futures):
            draw, spec = futures.pop(future)
            try:
                row = future.result()
            except Exception as err:  # noqa: BLE001 -- the task was lost (KilledWorker, cancelled): a failed row
                row = {"draw": draw, "controller": spec.name, "status": "failed",
                       "error": f"{type(err).__name__}: {' '.join(str(err).split())[:500]}", "diverged": None,
                       "divergence": "", "steps": None, "clamped_words": "", "wall_s": None, "cpu_s": None, "worker": None,
                       **dict.fromkeys(METRICS)}
            future.release()
            if row["status"] == "failed":
                failed_draws.add(draw)
            left[draw] -= 1
            if left[draw] == 0:
                bar.update(1)
            bar.set_postfix(failed=len(failed_draws))
            yield row
    finally:
        bar.close()


def _row_context(draw: int, params: dict, campaign: Campaign) -> dict:
    """The drawn parameters and the scenario file of a draw, for its rows."""
    values = {key: list(v) if isinstance(v, tuple) else v for key, v in params[draw].items()}
    return {"scenario": f"{DRAWS}/draw-{draw:05d}.toml", **values}


def _claim(out: Path, campaign: Campaign, duration: float, specs: list[ControllerSpec]) -> dict:
    """campaign.json: write it, or check that the folder's runs are of this campaign and these controllers."""
    meta = {"campaign": str(campaign.path), "fingerprint": campaign.fingerprint, "duration_s": duration,
            "controllers": {s.name: s.to_dict() for s in specs}}
    path = out / META
    if path.is_file():
        old = json.loads(path.read_text())
        if old.get("fingerprint") != meta["fingerprint"]:
            raise CampaignError(f"{out}: holds runs of another campaign ({old.get('campaign')}: other base, seed, "
                                "distributions or divergence limit); choose another --out")
        if old.get("duration_s") != duration:
            raise CampaignError(f"{out}: holds runs of {old.get('duration_s')} s, not {duration} s; choose another --out")
        for name, spec in meta["controllers"].items():
            before = old["controllers"].get(name)
            if before and (before["design_sha256"], before["library_sha256"], before["law"], before["flavour"]) != \
                    (spec["design_sha256"], spec["library_sha256"], spec["law"], spec["flavour"]):
                raise CampaignError(f"{out}: controller {name!r} ran another design, library or law there; "
                                    "give it another name or choose another --out")
        meta["controllers"] = {**old["controllers"], **meta["controllers"]}
    path.write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def read_journal(path: str | Path) -> dict[tuple[int, str], dict]:
    """The runs stored in a journal (rows.jsonl): the last row of each (draw, controller).

    Parameters
    ----------
    path : str or Path
        rows.jsonl; missing means none.

    Returns
    -------
    dict of (int, str) to dict
        (draw, controller) -> row. A torn last line (the client stopped while writing it) is ignored.
    """
    path = Path(path)
    rows = {}
    if not path.is_file():
        return rows
    lines = path.read_text().splitlines()
    for n, line in enumerate(lines):
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            if n == len(lines) - 1:
                break
            raise CampaignError(f"{path}: line {n + 1} is not a row (not JSON); the journal is damaged") from None
        rows[(row["draw"], row["controller"])] = row
    return rows


def _drop_torn_tail(path: Path) -> None:
    """Cut a journal's torn last line (the client stopped while writing it) before appending to it."""
    if path.is_file():
        text = path.read_text()
        if text and not text.endswith("\n"):
            path.write_text(text[:text.rfind("\n") + 1])


def results_schema(campaign: Campaign) -> pa.Schema:
    """The results table's columns and types.

    Parameters
    ----------
    campaign : Campaign
        Its varied keys are columns (named by the scenario key, in the schema's units).

    Returns
    -------
    pyarrow.Schema
        draw, controller, status, error, diverged, divergence, scenario, the parameters, steps, the metrics.
    """
    def kind(value):
        if isinstance(value, bool):
            return pa.bool_()
        if isinstance(value, int):
            return pa.int64()
        if isinstance(value, float):
            return pa.float64()
        if isinstance(value, tuple):
            return pa.list_(pa.float64())
        return pa.string()

    fields = [("draw", pa.int64()), ("controller", pa.string()), ("status", pa.string()), ("error", pa.string()),
              ("diverged", pa.bool_()), ("divergence", pa.string()), ("scenario", pa.string())]
    fields += [(key, kind(v.base_value)) for key, v in campaign.vary.items()]
    fields += [("steps", pa.int64())] + [(m, pa.int64() if m == "clamped_steps" else pa.float64()) for m in METRICS]
    fields += [(name, pa.float64()) for name in TIMING_COLUMNS]
    return pa.schema(fields)


def steps_per_cpu_s(row: dict) -> float | None:
    """A run's speed: its closed-loop steps per CPU second of the thread that ran it (None if failed).

    Parameters
    ----------
    row : dict
        A journal row (steps, cpu_s).

    Returns
    -------
    float or None
        Steps per CPU second.
    """
    steps, cpu = row.get("steps"), row.get("cpu_s")
    return steps / cpu if steps and cpu else None


def cost_per_step(rows: list[dict]) -> dict:
    """How evenly the runs cost: CPU time per closed-loop step, its median and max over the runs.

    A run near divergence must not cost more per step than the others (issue 27): the ratio
    max / median is the figure to watch.

    Parameters
    ----------
    rows : list of dict
        Journal rows.

    Returns
    -------
    dict
        runs measured, median and max CPU time per step (us), their ratio, the draw and
        controller of the slowest run, and the median steps per CPU second.
    """
    timed = [(r["cpu_s"] / r["steps"], r) for r in rows if steps_per_cpu_s(r)]
    if not timed:
        return {"runs": 0}
    per_step = np.array([c for c, _ in timed])
    median = float(np.median(per_step))
    slowest, row = max(timed, key=lambda item: item[0])
    return {"runs": len(timed), "median_us_per_step": round(median * 1e6, 4),
            "max_us_per_step": round(slowest * 1e6, 4), "max_over_median": round(slowest / median, 3),
            "slowest": {"draw": row["draw"], "controller": row["controller"]},
            "median_steps_per_cpu_s": round(1.0 / median)}


def write_results(path: str | Path, rows: list[dict], campaign: Campaign) -> Path:
    """results.parquet from the rows, written to a temporary file then renamed into place.

    Parameters
    ----------
    path : str or Path
        The Parquet file.
    rows : list of dict
        Journal rows, in the table's order.
    campaign : Campaign
        For the parameter columns' types.

    Returns
    -------
    Path
        The file.
    """
    path = Path(path)
    schema = results_schema(campaign)
    table = pa.Table.from_pylist([{name: row.get(name) for name in schema.names} | {"steps_per_cpu_s": steps_per_cpu_s(row)}
                                  for row in rows], schema=schema)
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)
    return path


def summarize(rows: list[dict], specs: list[ControllerSpec], campaign: Campaign, meta: dict, n_draws: int) -> dict:
    """summary.json: per controller, the metrics' percentiles, the diverged and failed runs, the worst draw.

    Parameters
    ----------
    rows : list of dict
        The campaign's rows.
    specs : list of ControllerSpec
        The controllers.
    campaign : Campaign
        The campaign.
    meta : dict
        campaign.json's content.
    n_draws : int
        Draws asked for.

    Returns
    -------
    dict
        campaign (file, base, seed, draws, duration, divergence limit, each varied key's
        distribution), controllers (design, library), and per controller: runs, ok, failed,
        diverged and their fractions and draws, the metrics' p50/p95/p99/max and the draw of the
        max (over the runs that did not fail; non-finite values left out and counted), and the
        worst draw (diverged first, else the largest e_max_um) with its scenario file.
    """
    summary = {"campaign": {"file": str(campaign.path), "base": campaign.base_name, "seed": campaign.seed,
                            "draws": n_draws, "duration_s": meta["duration_s"],
                            "divergence_limit_um": campaign.divergence_limit_um,
                            "varied": {k: v.describe() for k, v in campaign.vary.items()}},
               "controllers": {s.name: s.to_dict() for s in specs},
               "units": UNITS, "worst_metric": WORST_METRIC, "cost_per_step": cost_per_step(rows), "per_controller": {}}
    for spec in specs:
        mine = [r for r in rows if r["controller"] == spec.name]
        ok = [r for r in mine if r["status"] == "ok"]
        failed = [r for r in mine if r["status"] == "failed"]
        diverged = [r for r in ok if r["diverged"]]
        stats = {}
        for metric in METRICS:
            values = [(r[metric], r["draw"]) for r in ok if r[metric] is not None and math.isfinite(r[metric])]
            if not values:
                continue
            array = np.array([v for v, _ in values], dtype=float)
            p50, p95, p99 = np.percentile(array, [50, 95, 99])
            top = max(values)
            stats[metric] = {"p50": float(p50), "p95": float(p95), "p99": float(p99), "max": float(top[0]),
                             "max_draw": int(top[1]), "non_finite": len(ok) - len(values)}
        worst = None
        ranked = sorted(ok, key=lambda r: (bool(r["diverged"]), _finite_or_inf(r[WORST_METRIC])), reverse=True)
        if ranked:
            w = ranked[0]
            worst = {"draw": w["draw"], "metric": WORST_METRIC, "value": _finite_or_none(w[WORST_METRIC]),
                     "diverged": bool(w["diverged"]), "divergence": w["divergence"], "scenario": w["scenario"],
                     "parameters": {k: w[k] for k in campaign.vary}}
        summary["per_controller"][spec.name] = {
            "runs": len(mine), "ok": len(ok), "failed": len(failed), "missing": n_draws - len(mine),
            "failed_fraction": len(failed) / len(mine) if mine else None,
            "diverged": len(diverged), "diverged_fraction": len(diverged) / len(ok) if ok else None,
            "failed_draws": [{"draw": r["draw"], "error": r["error"]} for r in failed],
            "diverged_draws": [{"draw": r["draw"], "why": r["divergence"]} for r in diverged],
            "metrics": stats, "worst": worst, "cost_per_step": cost_per_step(mine)}
    return summary


def summary_text(summary: dict) -> str:
    """A few lines for the terminal: per controller, failed and diverged counts and e_max's p50/p95/max.

    Parameters
    ----------
    summary : dict
        `summarize`'s result.

    Returns
    -------
    str
        The lines.
    """
    lines = []
    for name, c in summary["per_controller"].items():
        e = c["metrics"].get(WORST_METRIC)
        spread = (f"e_max p50 {e['p50']:.4g} / p95 {e['p95']:.4g} / max {e['max']:.4g} um (draw {e['max_draw']})"
                  if e else "no finished run")
        lines.append(f"  {name:14s} {c['ok']:4d} ok, {c['failed']} failed, {c['diverged']} diverged; {spread}")
    return "\n".join(lines)


def _finite_or_inf(value) -> float:
    return math.inf if value is None or not math.isfinite(value) else value


def _finite_or_none(value):
    return value if value is not None and math.isfinite(value) else None


def _json_default(value):
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"not JSON: {value!r}")
