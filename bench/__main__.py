"""``python -m bench [--quick] [--json] [--only SUITE] [--out FILE]``.

Full mode writes ``bench/results/<date>.json``; ``--quick`` is the few-minutes version.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bench import single_core

single_core.pin_environment()   # before numpy / torch / OpenCV are imported anywhere

from bench import run as runner  # noqa: E402
from bench.sizes import SIZES  # noqa: E402


def _human(results: dict) -> str:
    lines = [f"homerisk benchmarks ({results['mode']}) on {results['machine']['cpu_model']}, "
             f"{results['machine']['cores']} cores"]
    for key, target in results["targets"].items():
        value = results[key]
        shown = "n/a" if value is None else f"{value:,.2f}" if abs(value) < 10 else f"{value:,.1f}"
        if target["target"] is None:
            lines.append(f"  {key:<36} {shown:>10}   (no target: measured as it is)")
            continue
        verdict = "" if target["met"] is None else ("  (target met)" if target["met"] else "  (TARGET MISSED)")
        sign = "≤" if target.get("at_most") else "≥"
        lines.append(f"  {key:<36} {shown:>10}   target {sign} {target['target']:g}{verdict}")
    for suite, medians in results["medians_s"].items():
        timing = results["suites"].get(suite, {}).get("timing", {})
        cpu, threads = timing.get("median_cpu_s") or {}, timing.get("threads") or {}
        shown = ", ".join(f"{side} {medians[side]:.4f}" + (f" (CPU {cpu[side]:.4f}, {threads.get(side)} threads)"
                                                         if side in cpu else "") for side in medians)
        lines.append(f"  {suite:<10} median s: {shown}")
    if results.get("frames_per_second_one_core") is None and results.get("frames_per_second_one_core_source"):
        lines.append(f"  real frames: {results['frames_per_second_one_core_source']}")
    for suite, error in results["errors"].items():
        lines.append(f"  {suite}: failed: {error}")
    if results.get("data_source"):
        lines.append(f"  priors data: {results['data_source']}")
    if results.get("written_to"):
        lines.append(f"  written to {results['written_to']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="smaller workloads: a few minutes on 2 cores")
    parser.add_argument("--smoke", action="store_true", help=argparse.SUPPRESS)  # tiny: the harness's own test
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    parser.add_argument("--only", action="append", choices=runner.SUITES, help="run only this suite (repeatable)")
    parser.add_argument("--out", help="also write the results to this file")
    parser.add_argument("--no-memory", action="store_true", help="skip the peak-memory subprocesses")
    parser.add_argument("--update", action="store_true",
                        help="with --only: replace those suites in the newest results file (full mode), or in "
                             "the results file --out names (any mode)")
    args = parser.parse_args(argv)
    size = SIZES["smoke" if args.smoke else "quick" if args.quick else "full"]
    into = Path(args.out) if args.update and args.out and Path(args.out).is_file() else None
    newest = into or (runner.latest() if size.write_results else None)
    if args.update and (not args.only or newest is None):
        parser.error("--update needs --only SUITE and an earlier results file: in bench/results/ (full mode) "
                     "or the one --out names")
    results = runner.run(size, tuple(args.only or runner.SUITES), memory=False if args.no_memory else None)
    if args.update and not results["errors"]:    # a failed re-measure leaves the file as it was
        results = runner.merge(json.loads(newest.read_text()), results)
        results["written_to"] = str(runner.write(results, newest))
    elif size.write_results and not args.only:
        results["written_to"] = str(runner.write(results))
    if args.out and not args.update:
        runner.write(results, Path(args.out))
    print(json.dumps(results, default=str) if args.json else _human(results))
    return 1 if results["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
