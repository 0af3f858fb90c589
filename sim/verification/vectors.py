"""Test vectors for the firmware: input streams as files, and the runner's output files.

Vector file (.vec): little-endian int32 words: N, then N records (pos_code, force_code, xd,
vd, ad) with the references in the design's Q formats. Output file (.out), written by
firmware_c/runner/pzc_runner.c: per step the DAC code, the word count W, then W state words.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from design.typed import Design, typed_design
from sim.loop.firmware import to_q


def write_vectors(path: str | Path, records: np.ndarray) -> Path:
    records = np.asarray(records, dtype=np.int64)
    if records.ndim != 2 or records.shape[1] != 5:
        raise ValueError("records must be an (N, 5) array of pos_code, force_code, xd, vd, ad")
    if records.min() < -2**31 or records.max() > 2**31 - 1:
        raise ValueError("records must fit int32")
    path = Path(path)
    data = np.concatenate([[len(records)], records.ravel()]).astype("<i4")
    path.write_bytes(data.tobytes())
    return path


def read_outputs(path: str | Path, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(codes (N,), words (N, W)) from a runner output file; W is the same every step."""
    data = np.frombuffer(Path(path).read_bytes(), dtype="<i4")
    if steps == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 0), dtype=np.int64)
    width = int(data[1]) + 2
    if len(data) != steps * width:
        raise ValueError(f"{path}: {len(data)} words, expected {steps} steps of {width}")
    table = data.reshape(steps, width).astype(np.int64)
    return table[:, 0], table[:, 2:]


def closed_loop_records(run: dict, design: Design) -> np.ndarray:
    """The input stream a closed-loop run fed its controller, in firmware units.

    `design` is the typed `Design`.
    """
    fp = typed_design(design, fixed_point_required=True).fixed_point
    f, lo, hi = fp.formats, fp.word_min, fp.word_max
    refs = [[to_q(v, f[c], lo, hi) for v in run[key]] for key, c in (("xd", "position"), ("vd", "velocity"), ("ad", "acceleration"))]
    return np.column_stack([run["pos_code"], run["force_code"], *refs]).astype(np.int64)


def random_extreme_records(design: Design, steps: int, seed: int = 0) -> np.ndarray:
    """Random and extreme inputs: full code ranges, runs of min and max codes, jumps between
    them, and references over the declared ranges and out to the word limits.

    `design` is the typed `Design`.
    """
    rng = np.random.default_rng(seed)
    design = typed_design(design, fixed_point_required=True)
    fp, ranges = design.fixed_point, design.ranges
    f, lo, hi = fp.formats, fp.word_min, fp.word_max
    rec = np.empty((steps, 5), dtype=np.int64)
    block = 1000
    for start in range(0, steps, block):
        n = min(block, steps - start)
        kind = rng.integers(0, 6)
        if kind == 0:    # uniform over the whole code range
            codes = rng.integers(0, 65536, size=(n, 2))
        elif kind == 1:  # held at an extreme
            codes = np.full((n, 2), rng.choice([0, 65535]))
        elif kind == 2:  # jumping between the extremes
            codes = rng.choice([0, 65535], size=(n, 2))
        elif kind == 3:  # a slow ramp with noise, like a real loop
            ramp = np.linspace(rng.integers(0, 65536), rng.integers(0, 65536), n)
            codes = np.clip(np.column_stack([ramp, ramp[::-1]]) + rng.normal(0, 3, (n, 2)), 0, 65535).astype(np.int64)
        else:            # mixtures of extremes and random codes
            codes = np.where(rng.random((n, 2)) < 0.5, rng.choice([0, 1, 65534, 65535], size=(n, 2)),
                             rng.integers(0, 65536, size=(n, 2)))
        rec[start:start + n, :2] = codes
        if rng.random() < 0.7:  # references inside their declared ranges
            xd = rng.uniform(ranges.position_min_m, ranges.position_max_m, n)
            vd = rng.uniform(-1, 1, n) * ranges.velocity_max_m_per_s
            ad = rng.uniform(-1, 1, n) * ranges.acceleration_max_m_per_s2
            rec[start:start + n, 2] = [to_q(v, f["position"], lo, hi) for v in xd]
            rec[start:start + n, 3] = [to_q(v, f["velocity"], lo, hi) for v in vd]
            rec[start:start + n, 4] = [to_q(v, f["acceleration"], lo, hi) for v in ad]
        else:                   # anywhere in the word, limits included
            rec[start:start + n, 2:] = np.where(rng.random((n, 3)) < 0.2, rng.choice([lo, hi], size=(n, 3)),
                                               rng.integers(lo, hi + 1, size=(n, 3)))
    return rec
