"""The report's robustness section, from a campaign's summary.json (python -m sim campaign).

Per controller: p50 / p95 / max of the tracking error, the free-motion error and the
impedance-realisation error, and the fraction of draws that diverged; the CDF figures; and a
plain statement of whether the paper's claim (the proposed law robust under thermal and load
disturbance, the PID not) holds on this plant, with the numbers it rests on.
"""
from __future__ import annotations

import json
from pathlib import Path

SHOWN = (("e_max_um", "e_max"), ("rms_um", "RMS"), ("free_motion_rms_um", "free-motion RMS"),
         ("impedance_realisation_rms_um", "impedance-realisation RMS"))


def read_summary(campaign_dir: str | Path) -> dict:
    """A campaign's summary.json.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign's output folder.

    Returns
    -------
    dict
        The summary (sim.experiments.campaign.summarize).
    """
    return json.loads((Path(campaign_dir) / "summary.json").read_text())


def _cell(stats: dict | None, key: str) -> str:
    return "-" if not stats else f"{stats[key]:.4g}"


def robustness_markdown(summary: dict, campaign_dir: str | Path, report_dir: str | Path) -> list[str]:
    """Markdown lines: the campaign, a table per controller, the claim, the CDF figures.

    Parameters
    ----------
    summary : dict
        The campaign's summary.json.
    campaign_dir : str or Path
        The campaign's output folder (figures are linked relative to the report).
    report_dir : str or Path
        The report's folder.

    Returns
    -------
    list of str
        The section's lines (errors in um).
    """
    c = summary["campaign"]
    lines = ["## Robustness: a Monte Carlo campaign over plant uncertainty", "",
             f"{c['draws']} draws of `{Path(c['file']).name}` (base scenario {c['base']}, seed {c['seed']}, "
             f"{c['duration_s']:g} s per run); a run diverged if a signal went non-finite or |x - xd| exceeded "
             f"{c['divergence_limit_um']:g} um. Varied: " +
             ", ".join(f"`{k}` ({v})" if isinstance(v, str) else f"`{k}`" for k, v in c["varied"].items()) + ".", "",
             "| controller | metric (um) | p50 | p95 | max | diverged |", "|---|---|---|---|---|---|"]
    per = summary["per_controller"]
    for name, ctrl in per.items():
        diverged = f"{ctrl['diverged']} of {ctrl['ok']}" + (f" ({ctrl['failed']} failed)" if ctrl["failed"] else "")
        for i, (metric, label) in enumerate(SHOWN):
            stats = ctrl["metrics"].get(metric)
            lines.append(f"| {name if i == 0 else ''} | {label} | {_cell(stats, 'p50')} | {_cell(stats, 'p95')} | "
                         f"{_cell(stats, 'max')} | {diverged if i == 0 else ''} |")
    lines += ["", claim_statement(summary), ""]
    figures = [Path(campaign_dir) / f for f in summary.get("figures", []) if "cdf_" in f]
    root = Path(report_dir).resolve()
    for figure in figures:
        try:
            link = figure.resolve().relative_to(root)
        except ValueError:
            link = figure.resolve()
        lines.append(f"![{figure.stem}]({link})")
    return lines


def claim_statement(summary: dict) -> str:
    """Whether the paper's claim holds in this campaign, in one paragraph with its numbers.

    The claim: the proposed law stays robust (no draw diverges) while the PID does not. The
    proposed law is the controller whose name starts with "smc"; every other is compared.

    Parameters
    ----------
    summary : dict
        The campaign's summary.json.

    Returns
    -------
    str
        The statement.
    """
    per = summary["per_controller"]
    smc = [n for n in per if n.startswith("smc")]
    others = [n for n in per if n not in smc]
    if not smc or not others:
        return "The campaign has no proposed law and PID side by side: the paper's claim is not tested here."
    proposed = per[smc[0]]
    held = proposed["diverged"] == 0 and proposed["failed"] == 0
    worse = [n for n in others if per[n]["diverged"] > 0]
    parts = [f"Proposed law ({smc[0]}): {proposed['diverged']} of {proposed['ok']} draws diverged"]
    for metric, label in SHOWN[2:]:
        stats = proposed["metrics"].get(metric)
        if stats:
            parts.append(f"p95 {label} {stats['p95']:.3g} um")
    text = "; ".join(parts) + ". "
    text += " ".join(f"{n}: {per[n]['diverged']} of {per[n]['ok']} diverged"
                     f"{', p95 e_max ' + format(per[n]['metrics']['e_max_um']['p95'], '.3g') + ' um' if 'e_max_um' in per[n]['metrics'] else ''}."
                     for n in others)
    steady = [n for n in others if n not in worse]
    if held and worse and steady:
        verdict = (" The proposed law held on every draw, and so did " + ", ".join(steady) + ", while "
                   f"{', '.join(worse)} did not: on this plant the paper's claim holds against "
                   f"{', '.join(worse)}, not against every PID.")
    elif held and worse:
        verdict = (" The paper's claim holds on this plant: the proposed law held on every draw while "
                   f"{', '.join(worse)} did not.")
    elif held:
        verdict = (" The proposed law held on every draw, but so did every PID here: on this plant the claim that "
                   "the PID is not robust is not borne out.")
    else:
        verdict = " The paper's claim does not hold on this plant: the proposed law diverged on some draws."
    return text + verdict
