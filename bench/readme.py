"""``python -m bench.readme``: the README's performance section, from the latest results file.

Rewrites only what lies between ``<!-- bench:start -->`` and ``<!-- bench:end -->``;
``--print`` shows the section instead of writing it.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bench.run import FORMAT, RESULTS_DIR, latest

ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- bench:start -->", "<!-- bench:end -->"


def _fmt(value: float | None, digits: int = 1) -> str:
    return "n/a" if value is None else f"{value:,.{digits}f}"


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


def _detect_rows(results: dict) -> list[str]:
    """The detector on real 640×480 frames: OpenCV DNN's forward pass against the project's detection,
    and detect + fuse + score per second (both cores)."""
    detect = results["suites"].get("detect")
    if not detect or results.get("detect_score_fps") is None:
        return []
    med, cpu, frames = detect["timing"]["median_s"], detect["timing"].get("median_cpu_s", {}), detect["facts"]["frames"]
    model, two = detect["facts"]["model"], detect["detect_ms_per_frame"]["two_threads"]
    size = "x".join(map(str, model["input_size"]))
    return [f"| Detecting objects in a real 640×480 frame ({model['name']} at {size}, {detect['facts']['frames_from'].split(' (')[0]}), "
            f"one thread each: OpenCV DNN's forward pass against homerisk's letterbox + ONNX Runtime + decode + NMS | "
            f"{_fmt(1000 * med['reference'] / frames)} ms per frame (CPU {_fmt(1000 * cpu.get('reference', float('nan')) / frames)}) | "
            f"{_fmt(1000 * med['project'] / frames)} ms per frame (CPU {_fmt(1000 * cpu.get('project', float('nan')) / frames)}; "
            f"ONNX Runtime on two threads {_fmt(two['wall_ms'])} ms) | **{_fmt(detect['timing']['ratio'], 2)}×** | |",
            f"| Detect + fuse + score real frames, frames per second, both cores (the next frame detected "
            f"while this one is scored) | | "
            f"**{_fmt(results['detect_score_fps'])}** | | {_target(results, 'detect_score_fps', ' fps')} |"]


def _target(results: dict, key: str, unit: str = "×") -> str:
    target = results["targets"][key]
    if target["target"] is None:
        return "none: measured as it is"
    sign = "≤" if target.get("at_most") else "≥"
    return f"{sign} {target['target']:g}{unit}{_mark(results, key)}"


def _provenance(results: dict) -> str:
    """Which suite ran when, on which commit, at which load (each suite records its own)."""
    parts = []
    for name, fig in results["suites"].items():
        load = fig.get("load_average")
        parts.append(f"{name} at {fig.get('measured_at') or results.get('started_at')}, code "
                     f"{fig.get('code_version') or results['machine'].get('code_version') or 'unknown'}"
                     + ("" if load is None else f", load {load:g}"))
    return "; ".join(parts)


def _score_rows(results: dict) -> list[str]:
    score = results["suites"].get("score")
    if not score:
        return []
    ms, cpu = score["ms_per_frame"], score.get("cpu_ms_per_frame", {})
    facts = score["facts"]
    rows = [f"| Scoring one NYU-size synthetic frame ({facts['frame_size']}, ~{facts['objects_per_frame']:.0f} objects, "
            f"3 types: centroids, graph, propagation, 3 heatmaps), one core; reference: numpy + OpenCV, "
            f"`bench/references/scoring_numpy.py` | {_fmt(ms['reference'])} ms per frame "
            f"(CPU {_fmt(cpu.get('reference'))}) | {_fmt(ms['project'])} ms per frame (CPU {_fmt(cpu.get('project'))}) | "
            f"**{_fmt(results['score_speedup_vs_reference'])}×** | {_target(results, 'score_speedup_vs_reference')} |"]
    real = score.get("real")
    if real:
        rows.append(f"| The same on the real NYU frames (`../shared/data/nyu/frames`), one core | "
                    f"{_fmt(real['ms_per_frame']['reference'])} ms per frame | {_fmt(real['ms_per_frame']['project'])} "
                    f"ms per frame | **{_fmt(real['timing']['ratio'])}×** | |")
    fps = results.get("frames_per_second_one_core")
    shown = _fmt(fps) if fps is not None else "not measured: " + str(results.get("frames_per_second_one_core_source"))
    cpu_fps = (real or {}).get("frames_per_second_cpu", {}).get("project")
    rows.append(f"| Frames per second, one core, real NYU frames (synthetic frames: "
                f"{_fmt(results.get('frames_per_second_one_core_synthetic'))}; from CPU time: "
                f"{_fmt(cpu_fps)}) | | **{shown}** | | "
                f"{_target(results, 'frames_per_second_one_core', '')} |")
    return rows


def _batched_rows(results: dict) -> list[str]:
    batched = results["suites"].get("batched")
    if not batched:
        return []
    med, facts = batched["timing"]["median_s"], batched["facts"]
    return [f"| Propagation of {facts['scenes']:,} scene graphs of {facts['objects_per_scene']} objects, 3 types: "
            f"batched torch on CPU against the production per-scene numba loop, one core | "
            f"{_fmt(med['reference'], 2)} s per batch | {_fmt(med['project'], 2)} s per batch | "
            f"**{_fmt(results['batched_speedup_vs_numba_loop'], 2)}×** | {_target(results, 'batched_speedup_vs_numba_loop')} |"]


def _priors_rows(results: dict) -> list[str]:
    priors = results["suites"].get("priors")
    if not priors or "cpu_ratio_vs" not in priors:
        return []
    cpu, wall, threads = priors["timing"]["median_cpu_s"], priors["timing"]["median_s"], priors["timing"]["threads"]
    reports = priors["facts"]["reports"]
    rows = []
    for key, side, what in (("priors_speedup_vs_pandas", "reference", "pandas (Arrow strings, pyarrow RE2)"),
                            ("priors_speedup_vs_polars", "polars", "polars")):
        rows.append(f"| Ingest + build priors of {reports:,} resampled NEISS reports, CPU time: {what} | "
                    f"{_fmt(cpu[side], 2)} s CPU ({_fmt(wall[side], 2)} s wall, {threads[side]} threads) | "
                    f"{_fmt(cpu['project'], 2)} s CPU ({_fmt(wall['project'], 2)} s wall, {threads['project']} threads) | "
                    f"**{_fmt(results[key], 2)}×** | {_target(results, key)} |")
    return rows


def _rebuild_rows(results: dict) -> list[str]:
    rows = []
    rebuild = (results["suites"].get("priors") or {}).get("rebuild")
    if results.get("rebuild_seconds_1m") is not None and rebuild:
        peers = [f"{name} {_fmt(results.get(f'rebuild_seconds_1m_{name}'), 2)} s "
                 f"(CPU {_fmt(results.get(f'rebuild_cpu_seconds_1m_{name}'), 2)})"
                 for name in ("pandas", "polars") if results.get(f"rebuild_seconds_1m_{name}") is not None]
        one = results.get("rebuild_seconds_1m_one_population")
        beside = "; ".join(peers + ([f"homerisk, population all only, {_fmt(one, 2)} s"] if one is not None else []))
        rows.append(f"| Nightly rebuild: ingest + build of {rebuild['reports']:,} reports "
                    f"(populations: {', '.join(rebuild['populations'])}, the same on every side), 2 cores | "
                    f"{beside} | **{_fmt(results['rebuild_seconds_1m'], 2)} s** "
                    f"(CPU {_fmt(results.get('rebuild_cpu_seconds_1m'), 2)}) | | {_target(results, 'rebuild_seconds_1m', ' s')} |")
    if results.get("rebuild_peak_rss_mb") is not None:
        rows.append(f"| Nightly rebuild, peak resident memory | | **{_fmt(results['rebuild_peak_rss_mb'], 0)} MB** | "
                    f"| {_target(results, 'rebuild_peak_rss_mb', ' MB')} |")
    return rows


def _meaning(results: dict) -> list[str]:
    lines = []
    score = results["suites"].get("score")
    fps = results.get("frames_per_second_one_core")
    if score:
        ms, cpu_ms = score["ms_per_frame"]["project"], score["cpu_ms_per_frame"]["project"]
        lines.append(f"- **A robot**: one synthetic frame takes {ms:.1f} ms on one core ({cpu_ms:.1f} ms of CPU); "
                     + (f"the real NYU frames run at {fps:,.0f} frames per second, " if fps else "")
                     + f"the competent numpy + OpenCV reference at {score['frames_per_second']['reference']:.1f} "
                     "frames per second on the synthetic frames.")
    batched = results["suites"].get("batched")
    if batched:
        ratio = results.get("batched_speedup_vs_numba_loop") or 0.0
        verdict = ("so on CPU the per-scene numba loop is the faster path and batched torch is the GPU path only"
                   if ratio < 1 else "so batched torch is ahead on CPU too")
        lines.append(f"- **Offline scoring**: batched torch propagates {batched['scenes_per_second']['project']:,.0f} "
                     f"scenes per second on one CPU core against {batched['scenes_per_second']['reference']:,.0f} for "
                     f"the production numba loop ({ratio:.2f}×), {verdict}.")
    priors = results["suites"].get("priors")
    if priors:
        per_million = priors["minutes_per_million_reports"]
        lines.append(f"- **A nightly rebuild**: ingest + priors take {per_million['project']:.2f} minutes per million "
                     f"reports of wall time ({per_million['reference']:.2f} with pandas"
                     + (f", {per_million['polars']:.2f} with polars" if "polars" in per_million else "")
                     + f") on {priors['facts']['reports']:,} reports resampled from the {priors['facts']['seed']}; "
                     "the peers give tables identical to the project's (checked before timing). The homerisk side "
                     "also persists a DuckDB warehouse and a versioned Parquet store; the peers keep nothing.")
    peaks = results.get("peak_rss_mb") or {}
    if peaks:
        added = {suite: (figures.get("memory") or {}) for suite, figures in results["suites"].items()}

        def side(suite, key, label, peak):
            extra = (added.get(suite) or {}).get(key, {}).get("added_mb")
            return f"{label} {peak} MB" + ("" if extra is None else f" ({extra} MB added by the run)")

        shown = "; ".join(f"{suite}: " + ", ".join(side(suite, key, "homerisk" if key == "project" else key, peak)
                                                   for key, peak in p.items())
                          for suite, p in peaks.items())
        lines.append(f"- Peak resident memory of each side (own process, the prepared workload included; "
                     f"the rebuild's is a process that only rebuilds): {shown}.")
    for suite, error in results.get("errors", {}).items():
        lines.append(f"- {suite}: not measured ({error}).")
    return lines


def _caveat(results: dict) -> list[str]:
    """A warning paragraph when the figures are not a full run on a quiet machine."""
    cores = results["machine"].get("cores") or 1
    loads = [fig.get("load_average") for fig in results["suites"].values() if fig.get("load_average") is not None]
    busy = max(loads, default=0.0) > cores
    if results["mode"] == "full" and not busy:
        return []
    what = [] if results["mode"] == "full" else [f"a {results['mode']}-mode run (smaller workloads)"]
    if busy:
        what.append(f"measured under load (load average up to {max(loads):g} on {cores} cores: wall times "
                    "stretched, CPU times steadier)")
    return [f"**Caveat**: {' and '.join(what)}; a full run on a quiet machine replaces these figures "
            "(`python -m bench && python -m bench.readme`).", ""]


def section(results: dict, source: str) -> str:
    """The Markdown between the markers."""
    m = results["machine"]
    lines = [
        f"Measured by `python -m bench` ({results['mode']} mode) on {m['cpu_model']}, {m['cores']} cores. "
        f"Each suite ran on its own: {_provenance(results)}. Every ratio is two implementations timed "
        "interleaved in the same run (medians of several repetitions); CPU time counts every thread. "
        f"Generated from `{source}` by `python -m bench.readme`; do not edit by hand.",
        "", *_caveat(results),
        "| workload | reference | homerisk | speed-up | target |",
        "|---|---:|---:|---:|---:|",
        *_score_rows(results), *_batched_rows(results), *_priors_rows(results), *_frame_rows(results), *_detect_rows(results),
        *_rebuild_rows(results),
        "", "What the figures mean:", "", *_meaning(results),
        "", "Reproduce: `.venv/bin/python -m bench` (writes `bench/results/<date>.json`), then "
            "`.venv/bin/python -m bench.readme`; `python -m bench --quick` is a few-minute check. "
            "Method, workloads and why each reference is fair: `docs/benchmarks.md`.",
    ]
    return "\n".join(lines)


def file_format(results: dict) -> int:
    """The results file's format: its own ``format``, else 2 when every suite's timing names its
    sides (files of the day the format was introduced), else 1."""
    if "format" in results:
        return int(results["format"])
    timings = [fig.get("timing") or {} for fig in results.get("suites", {}).values()]
    return 2 if timings and all("sides" in t for t in timings) else 1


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
    if file_format(results) < FORMAT:
        print(f"bench.readme: {path} was written before the current references and keys (format "
              f"{file_format(results)}, not {FORMAT}); run `python -m bench` first.", file=sys.stderr)
        return 1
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
