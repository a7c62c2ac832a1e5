"""Measures the annotation app's saves (docs/annotation.md, "Measurements"):
``python -m bench.annotation_save [--lines N] [--saves K] [--json]``.

A live uvicorn server on loopback with the demo's six rooms and a set already holding ``--lines``
annotations (default 280: the paper's 14 people × 20 scenes); then ``--saves`` saves one after the
other over one keep-alive HTTP connection (each rewrites the whole file atomically under the lock),
timed from request to answer; then 20 saves at once from 5 annotators, and the lines they left.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import numpy as np

from annotation.app import create_app
from annotation.scenes import scenes_from_source
from annotation.server import running_server
from annotation.store import AnnotationStore, write_atomic
from demo_data.scenes import demo_scenes
from evaluation.annotations import read_annotations

POLYGON = [[100.0, 100.0], [220.0, 110.0], [180.0, 240.0], [90.0, 200.0]]


def _line(scene_id: str, who: str, kind: str = "fire") -> dict:
    return {"scene_id": scene_id, "annotator": who, "risk": True, "type": kind, "regions": [POLYGON]}


def measure(lines: int = 280, saves: int = 200) -> dict:
    scenes = scenes_from_source(demo_scenes())
    ids = [s.scene_id for s in scenes.scenes]
    with tempfile.TemporaryDirectory() as tmp:
        store = AnnotationStore(Path(tmp) / "bench", scenes.types)
        # the set so far: `lines` lines of other people, as the file a real session would hold
        other = [_line(ids[k % len(ids)], f"person{k // len(ids):03d}") for k in range(lines)]
        write_atomic(store.path, "".join(json.dumps(r) + "\n" for r in other))
        size_kb = store.path.stat().st_size / 1024
        with running_server(create_app(scenes, store, set_name="bench")) as url, httpx.Client(base_url=url) as http:
            latencies = []
            for k in range(saves):
                start = time.perf_counter()
                response = http.post("/api/annotations", json=_line(ids[k % len(ids)], "timer", ("cut", "fire")[k % 2]))
                latencies.append(time.perf_counter() - start)
                response.raise_for_status()
            who = ["ana", "ben", "cleo", "dan", "eve"]
            burst = [_line(ids[s], name) for name in who for s in range(4)]
            with ThreadPoolExecutor(len(burst)) as pool:
                start = time.perf_counter()
                codes = list(pool.map(lambda r: http.post("/api/annotations", json=r).status_code, burst))
                burst_s = time.perf_counter() - start
        saved = {(a.scene_id, a.annotator) for a in read_annotations(store.path, scenes.types)}
        direct = []                       # the same save without HTTP: read + check + atomic rewrite + fsyncs
        for k in range(min(saves, 50)):
            start = time.perf_counter()
            store.save(_line(ids[k % len(ids)], "timer", ("fire", "cut")[k % 2]))
            direct.append(time.perf_counter() - start)
    expected = {(r["scene_id"], r["annotator"]) for r in burst}
    ms = 1000.0 * np.asarray(latencies)
    return {
        "file_lines_before": lines, "file_kb_before": round(size_kb, 1), "saves_timed": saves,
        "save_latency_ms": {"median": round(float(np.median(ms)), 2), "p95": round(float(np.percentile(ms, 95)), 2),
                            "max": round(float(ms.max()), 2)},
        "store_save_ms_median": round(1000.0 * float(np.median(direct)), 2),
        "concurrent": {"saves": len(burst), "annotators": len(who), "answered_200": codes.count(200),
                       "lines_lost": len(expected - saved), "wall_s": round(burst_s, 3)},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=280)
    parser.add_argument("--saves", type=int, default=200)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = measure(args.lines, args.saves)
    if args.json:
        print(json.dumps(out))
        return
    lat, c = out["save_latency_ms"], out["concurrent"]
    print(f"save into a set of {out['file_lines_before']} lines ({out['file_kb_before']} KiB), {out['saves_timed']} saves: "
          f"median {lat['median']} ms, p95 {lat['p95']} ms, max {lat['max']} ms "
          f"(the store alone, no HTTP: median {out['store_save_ms_median']} ms)")
    print(f"{c['saves']} concurrent saves from {c['annotators']} annotators: {c['answered_200']} answered 200, "
          f"{c['lines_lost']} lines lost, {c['wall_s']} s")


if __name__ == "__main__":
    main()
