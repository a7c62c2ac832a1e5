"""``python -m bench.readme``: the README's performance section, from the latest results file.

Rewrites only what lies between ``<!-- bench:start -->`` and ``<!-- bench:end -->``;
``--print`` shows the section instead of writing it.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bench.run import RESULTS_DIR, latest

ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- bench:start -->", "<!-- bench:end -->"
ROWS = (  # headline key, suite, what the row measures, unit of the medians
    ("score_speedup_vs_reference", "score", "Scoring one NYU-size frame (640×480, ~25 objects, 3 types: "
     "centroids, graph, propagation, 3 heatmaps), one core", "ms per frame"),
    ("batched_propagation_speedup", "batched", "Propagation of 50-object scene graphs, 3 types, batched torch vs "
     "a per-scene loop, one core", "s per batch"),
    ("priors_speedup_vs_pandas", "priors", "Ingest + build priors (single and pair counts, share filter, "
     "smoothing) on resampled NEISS reports", "s per build"),
)


def _fmt(value: float | None, digits: int = 1) -> str:
    return "n/a" if value is None else f"{value:,.{digits}f}"


def _medians(results: dict, suite: str) -> tuple[float | None, float | None]:
    figures = results["suites"].get(suite)
    if not figures:
        return None, None
    med = figures["timing"]["median_s"]
    if suite == "score":
        return figures["ms_per_frame"]["reference"], figures["ms_per_frame"]["project"]
    return med["reference"], med["project"]


def _mark(results: dict, key: str) -> str:
    met = results["targets"][key]["met"]
    return "" if met is None else (" ✓" if met else " ✗ missed")


def _frame_rows(results: dict) -> list[str]:
    """Rows for the per-frame keys without a reference implementation: scoring for a household
    against scoring for nobody (a ratio), and a costmap export in ms per frame."""
    rows = []
    household = results["suites"].get("household")
    if household and results.get("household_scoring_ratio") is not None:
        ms = household["ms_per_frame"]
        target = results["targets"]["household_scoring_ratio"]["target"]
        residents = len(household["facts"].get("residents") or ())
        rows.append(f"| Scoring for a {residents}-resident household, "
                    f"against scoring for nobody, one core | {_fmt(ms['reference'])} ms per frame | "
                    f"{_fmt(ms['project'])} ms per frame | **{_fmt(results['household_scoring_ratio'], 2)}×** | "
                    f"≥ {target:g}×{_mark(results, 'household_scoring_ratio')} |")
    costmap = results["suites"].get("costmap")
    if costmap and results.get("costmap_ms_per_frame") is not None:
        target = results["targets"]["costmap_ms_per_frame"]["target"]
        rows.append(f"| Navigation costmap export of one 640×480 frame (all types), one core | "
                    f"{_fmt(costmap['ms_per_frame']['scoring'])} ms (scoring it) | "
                    f"**{_fmt(results['costmap_ms_per_frame'])} ms** | "
                    f"{_fmt(results.get('costmap_to_scoring'), 2)}× scoring | ≤ {target:g} ms"
                    f"{_mark(results, 'costmap_ms_per_frame')} |")
    return rows


def section(results: dict, source: str) -> str:
    """The Markdown between the markers."""
    m = results["machine"]
    lines = [
        f"Measured by `python -m bench` ({results['mode']} mode) on {m['cpu_model']}, {m['cores']} cores, "
        f"{results['started_at'][:10]}, code {m.get('code_version') or 'unknown'}; every ratio is two "
        "implementations timed interleaved in the same run (medians of "
        "several repetitions). Generated from "
        f"`{source}` by `python -m bench.readme`; do not edit by hand.",
        "",
        *([f"Suites re-measured later (`python -m bench --only SUITE --update`): " + "; ".join(
            f"{name} at {fig.get('measured_at') or 'the first full run'}, code {fig.get('code_version') or 'unknown'}"
            for name, fig in results["suites"].items()) + ".", ""] if results.get("updated_at") else []),
        "| workload | reference | homerisk | speed-up | target |",
        "|---|---:|---:|---:|---:|",
    ]
    for key, suite, what, unit in ROWS:
        ref, ours = _medians(results, suite)
        target = results["targets"][key]
        mark = "" if results[key] is None else (" ✓" if target["met"] else " ✗ missed")
        digits = 1 if suite == "score" else 2
        lines.append(f"| {what} | {_fmt(ref, digits)} {unit} | {_fmt(ours, digits)} {unit} | "
                     f"**{_fmt(results[key])}×** | ≥ {target['target']:g}×{mark} |")
    fps = results.get("frames_per_second_one_core")
    fps_target = results["targets"]["frames_per_second_one_core"]["target"]
    lines.append(f"| Frames per second, one core (homerisk scoring path) | | **{_fmt(fps)}** | | ≥ {fps_target:g} |")
    lines += _frame_rows(results)
    rebuild = (results["suites"].get("priors") or {}).get("rebuild")
    if results.get("rebuild_seconds_1m") is not None and rebuild:
        limit = results["targets"]["rebuild_seconds_1m"]
        lines.append(f"| Nightly rebuild: ingest + build of {rebuild['reports']:,} reports "
                     f"(populations: {', '.join(rebuild['populations'])}) | "
                     f"{_fmt(results.get('rebuild_seconds_1m_pandas'), 2)} s (pandas) | "
                     f"**{_fmt(results['rebuild_seconds_1m'], 2)} s** | | ≤ {limit['target']:g} s"
                     f"{' ✓' if limit['met'] else ' ✗ missed'} |")
    if results.get("rebuild_peak_rss_mb") is not None:
        limit = results["targets"]["rebuild_peak_rss_mb"]
        lines.append(f"| Nightly rebuild, peak resident memory | | **{_fmt(results['rebuild_peak_rss_mb'], 0)} MB** | "
                     f"| ≤ {limit['target']:g} MB{' ✓' if limit['met'] else ' ✗ missed'} |")
    lines += ["", "What the figures mean:", ""]
    score = results["suites"].get("score")
    if score:
        ms = score["ms_per_frame"]["project"]
        lines.append(f"- **A robot**: one frame costs {ms:.1f} ms of one core, {fps:,.0f} frames per second; at a "
                     f"30 Hz camera that is {100 * 30 * ms / 1000:.0f} % of one core "
                     f"(the straightforward reference manages {score['frames_per_second']['reference']:.1f} "
                     "frames per second).")
    batched = results["suites"].get("batched")
    if batched:
        lines.append(f"- **Offline scoring**: propagation runs at {batched['scenes_per_second']['project']:,.0f} "
                     f"scenes of {batched['facts']['objects_per_scene']} objects per second batched, against "
                     f"{batched['scenes_per_second']['reference']:,.1f} scene by scene.")
    priors = results["suites"].get("priors")
    if priors:
        per_million = priors["minutes_per_million_reports"]
        lines.append(f"- **A nightly rebuild**: ingest + priors take {per_million['project']:.2f} minutes per million "
                     f"reports ({per_million['reference']:.2f} with pandas) on "
                     f"{priors['facts']['reports']:,} reports resampled from the {priors['facts']['seed']}; "
                     "the two give identical tables.")
    peaks = results.get("peak_rss_mb") or {}
    if peaks:
        added = {suite: (figures.get("memory") or {}) for suite, figures in results["suites"].items()}

        def side(suite, key, label, peak):
            extra = (added.get(suite) or {}).get(key, {}).get("added_mb")
            return f"{label} {peak} MB" + ("" if extra is None else f" ({extra} MB added by the run)")

        shown = "; ".join(f"{suite}: {side(suite, 'reference', 'reference', p['reference'])}, "
                          f"{side(suite, 'project', 'homerisk', p['project'])}"
                          for suite, p in peaks.items())
        lines.append(f"- Peak resident memory of each side (own process, the prepared workload included; "
                     f"the rebuild's is a process that only rebuilds): {shown}.")
    for suite, error in results.get("errors", {}).items():
        lines.append(f"- {suite}: not measured ({error}).")
    lines += ["", "Reproduce: `.venv/bin/python -m bench` (writes `bench/results/<date>.json`), then "
              "`.venv/bin/python -m bench.readme`; `python -m bench --quick` is a few-minute check. "
              "Method and decisions: `docs/benchmarks.md`."]
    return "\n".join(lines)


def replace_section(text: str, body: str) -> str:
    if START not in text or END not in text or text.index(START) > text.index(END):
        raise ValueError(f"the README lacks the markers {START} … {END}")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{START}\n{body}\n{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.readme", description=__doc__)
    parser.add_argument("--results", type=Path, help="results file (default: the newest in bench/results/)")
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md")
    parser.add_argument("--print", action="store_true", help="print the section instead of writing the README")
    args = parser.parse_args(argv)
    path = args.results or latest(RESULTS_DIR)
    if path is None:
        print("bench.readme: no results file in bench/results/; run `python -m bench` first.", file=sys.stderr)
        return 1
    results = json.loads(path.read_text())
    try:
        source = path.resolve().relative_to(ROOT)
    except ValueError:
        source = path
    body = section(results, str(source))
    if args.print:
        print(body)
        return 0
    try:
        args.readme.write_text(replace_section(args.readme.read_text(), body))
    except ValueError as err:
        print(f"bench.readme: {args.readme}: {err}.", file=sys.stderr)
        return 1
    print(f"bench.readme: wrote the performance section of {args.readme} from {source}.", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
