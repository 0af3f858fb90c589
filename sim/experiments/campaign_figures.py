"""PNG figures of a campaign: a CDF per metric (a line per controller), and the worst-draw metric
against each varied parameter (a panel per parameter, a colour per controller)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.experiments.campaign_run import METRICS, UNITS
from sim.experiments.figures import _save, plt


def campaign_figures(rows: list[dict], specs: list, campaign, out_dir: Path, worst_metric: str) -> list[Path]:
    """Write the campaign's figures.

    Parameters
    ----------
    rows : list of dict
        The campaign's rows (failed ones are left out of the figures).
    specs : list of ControllerSpec
        The controllers, in legend order.
    campaign : Campaign
        Its varied keys are the parameters.
    out_dir : Path
        Folder for the PNG files; made if missing.
    worst_metric : str
        The metric that ranks the draws (plotted against each parameter).

    Returns
    -------
    list of Path
        cdf_<metric>.png for each metric with a finite value, then <worst_metric>_vs_parameters.png.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ok = [r for r in rows if r["status"] == "ok"]
    paths = []
    for metric in METRICS:
        series = {s.name: np.sort(_finite([r[metric] for r in ok if r["controller"] == s.name])) for s in specs}
        series = {name: v for name, v in series.items() if v.size}
        if not series:
            continue
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for name, values in series.items():
            fraction = np.arange(1, values.size + 1) / values.size
            ax.step(np.concatenate([[values[0]], values]), np.concatenate([[0.0], fraction]), where="post",
                    label=f"{name} ({values.size} runs)")
        _log_if_wide(ax, np.concatenate(list(series.values())), "x")
        unit = UNITS[metric]
        ax.set(xlabel=f"{metric}" + (f" ({unit})" if unit else ""), ylabel="fraction of draws <= value",
               title=f"{campaign.path.name}: CDF of {metric}", ylim=(0, 1.02))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        paths.append(_save(fig, out_dir / f"cdf_{metric}.png"))
    paths.append(_against_parameters(ok, specs, campaign, worst_metric, out_dir / f"{worst_metric}_vs_parameters.png"))
    return paths


def _against_parameters(ok, specs, campaign, metric, path):
    keys = list(campaign.vary)
    ncols = min(3, len(keys))
    nrows = -(-len(keys) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.4 * ncols, 3.4 * nrows), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    values_all = []
    for ax, key in zip(axes.flat, keys):
        vary = campaign.vary[key]
        choices = [tuple(v) if isinstance(v, list) else v for v in (vary.values or ())]
        categorical = vary.distribution == "choice" and not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                                for v in choices)
        for n, spec in enumerate(specs):
            mine = [r for r in ok if r["controller"] == spec.name and r[metric] is not None and np.isfinite(r[metric])]
            x = [_position(r[key], choices, vary.relative, vary.base_value) if categorical else r[key] for r in mine]
            y = [r[metric] for r in mine]
            values_all += y
            diverged = [bool(r["diverged"]) for r in mine]
            colour = colours[n % len(colours)]
            ax.scatter([a for a, d in zip(x, diverged) if not d], [b for b, d in zip(y, diverged) if not d], s=12,
                       alpha=0.7, color=colour, label=spec.name)
            if any(diverged):
                ax.scatter([a for a, d in zip(x, diverged) if d], [b for b, d in zip(y, diverged) if d], s=40,
                           marker="x", color=colour, label=f"{spec.name} diverged")
        if categorical:
            ax.set_xticks(range(len(choices)))
            ax.set_xticklabels([str(list(c)) if isinstance(c, tuple) else str(c) for c in choices], rotation=30,
                               ha="right", fontsize=7)
        else:
            ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
        if metric == "e_max_um":
            ax.axhline(campaign.divergence_limit_um, color="0.4", lw=0.8, ls="--")
        ax.set(xlabel=key, ylabel=f"{metric} ({UNITS[metric]})" if UNITS[metric] else metric)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(keys):]:
        ax.axis("off")
    if values_all:
        for ax in list(axes.flat)[:len(keys)]:
            _log_if_wide(ax, np.array(values_all), "y")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower right", fontsize=8)
    limit = f" (dashed: divergence limit {campaign.divergence_limit_um:g} um)" if metric == "e_max_um" else ""
    fig.suptitle(f"{campaign.path.name}: {metric} of each draw against each varied parameter{limit}")
    return _save(fig, path)


def _position(value, choices, relative, base):
    value = tuple(value) if isinstance(value, list) else value
    for i, choice in enumerate(choices):
        if (base * choice if relative else choice) == value:
            return i
    return np.nan


def _finite(values) -> np.ndarray:
    array = np.array([v for v in values if v is not None], dtype=float)
    return array[np.isfinite(array)]


def _log_if_wide(ax, values, axis):
    """A log axis when every value is positive and they span more than two decades."""
    if values.size and np.all(values > 0) and values.max() > 100 * values.min():
        (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
