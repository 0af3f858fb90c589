"""libFuzzer alone on committed firmware (make fuzz):

    python -m sim.verification.fuzz [--seconds S | --runs N] [--seed N] [--firmware DIR] [--out DIR]

Builds firmware_c/fuzz/pzc_fuzz.c with the step (clang, ASan + UBSan, fatal; sim.verification.verify.run_fuzzer),
runs it from the committed corpus and writes OUT/summary.json: executions, seconds, execs/s, seed,
finding. Exits 1 on a finding (the reproducer is OUT/crash-*) or when the fuzzer did not run.
"""
from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path

from design.errors import run_cli
from sim.verification.tools import require
from sim.verification.verify import ROOT, run_fuzzer, tool_version


def main(argv=None, prog: str = "python -m sim.verification.fuzz") -> int:
    parser = argparse.ArgumentParser(prog=prog)
    parser.add_argument("--seconds", type=int, default=60, help="time limit (libFuzzer -max_total_time)")
    parser.add_argument("--runs", type=int, help="a run count (libFuzzer -runs) instead of the time limit")
    parser.add_argument("--seed", type=int, help="libFuzzer -seed (default: libFuzzer draws one)")
    parser.add_argument("--firmware", default=str(ROOT / "firmware_c" / "generated"), help="generated sources")
    parser.add_argument("-o", "--out", default=str(ROOT / "build" / "fuzz"))
    args = parser.parse_args(argv)
    require(parser.prog, "clang")  # with libFuzzer's runtime
    return run_cli(prog, lambda: _run(args))


def _run(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    limit = {"runs": args.runs} if args.runs is not None else {"seconds": args.seconds}
    result = run_fuzzer(Path(args.firmware), out, seed=args.seed, **limit)
    summary = {"firmware": args.firmware, "limit": limit, **result,
               "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
               "clang": tool_version("clang")}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if result["execs"] is None:
        print(f"fuzz: FAILED: no run: {result.get('problem', '')}")
        return 1
    print(f"fuzz: {result['execs']:,} executions in {result['seconds']} s ({result['execs_per_s']:,} execs/s), seed {result['seed']}: "
          + (f"FINDING, reproducer {result.get('artifact', '?')}\n{result.get('problem', '')}" if result["finding"] else "no finding"))
    print(f"fuzz: summary in {out / 'summary.json'}")
    return 1 if result["finding"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
