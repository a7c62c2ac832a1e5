"""Score runs on disk: ``$HOME/scores/<RUN>/`` exactly as DESIGN §7 and docs/architecture.md.

Layout (primary mode at the top, each other mode under ``modes/<mode>/``)::

    run.json             run, prior_version, params, source, modes (primary first), scenes, created_at
    objects.parquet      grain: one row per (scene, object, accident type); excluded objects flagged
    scenes.parquet       grain: one row per (scene, accident type)
    edges.parquet        grain: one row per (scene, accident type, neighbour → object) that raised risk
    heatmaps/<scene>.npz          one float32 H×W map in [0, 1] per type (compressed), after propagation
    heatmaps_initial/<scene>.npz  the same before propagation
    modes/<mode>/{objects.parquet, scenes.parquet, edges.parquet, heatmaps/, heatmaps_initial/}
    baseline/{objects.parquet, scenes.parquet, heatmaps/}   household runs: the same scenes for
                         population ``all`` (primary mode, maps after propagation), for the report

A run is written into a staging folder and renamed into place, so a reader never sees half a run.
"""
from __future__ import annotations

import json
import re
import shutil
import uuid
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable
from urllib.parse import quote

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from estimator.scoring import SceneResult
from warehouse import faults
from warehouse.errors import UserError

OBJECT_COLUMNS = [("scene_id", pa.string()), ("object_id", None), ("label", pa.string()),
                  ("accident_type", pa.string()), ("prior", pa.float64()), ("risk_initial", pa.float64()),
                  ("risk_final", pa.float64()), ("excluded", pa.bool_()), ("exclusion_reason", pa.string()),
                  ("depth_valid", pa.bool_()), ("x", pa.float64()), ("y", pa.float64()), ("z", pa.float64()),
                  ("role", pa.string()),
                  ("resident", pa.string()), ("population", pa.string())]   # whose prior (household runs; else null)
SCENE_COLUMNS = [("scene_id", pa.string()), ("accident_type", pa.string()), ("max_risk", pa.float64()),
                 ("risky", pa.bool_()), ("scene_type", pa.string()), ("iterations", pa.int64()),
                 ("converged", pa.bool_()), ("threshold", pa.float64())]
EDGE_COLUMNS = [("scene_id", pa.string()), ("accident_type", pa.string()), ("from_object", None),
                ("to_object", None), ("weight", pa.float64()), ("contribution", pa.float64())]
BASELINE = "baseline"
_SAFE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


def heatmap_name(scene_id: str) -> str:
    """The file name of a scene's maps: ``<scene_id>.npz``, percent-encoded if the id is not a safe name."""
    return (scene_id if _SAFE.fullmatch(scene_id) else quote(scene_id, safe="")) + ".npz"


def mode_dir(run_dir: Path, mode: str, primary: str) -> Path:
    """Where a mode's tables live: the run folder for the primary mode, else ``modes/<mode>``."""
    return Path(run_dir) if mode == primary else Path(run_dir) / "modes" / mode


def new_run_id() -> str:
    """``<UTC time>-<random>``: sorts by creation time, never collides."""
    return datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ") + "-" + uuid.uuid4().hex[:6]


class _Tables:
    """Rows of one mode's tables, accumulated scene by scene."""

    def __init__(self):
        self.objects: list[dict] = []
        self.scenes: list[dict] = []
        self.edges: list[dict] = []


def _table(rows: list[dict], columns, id_type: pa.DataType) -> pa.Table:
    schema = pa.schema([(name, id_type if kind is None else kind) for name, kind in columns])
    data = {name: [row[name] for row in rows] for name, _ in columns}
    if id_type == pa.string():
        for name, kind in columns:
            if kind is None:
                data[name] = [None if v is None else str(v) for v in data[name]]
    return pa.Table.from_pydict(data, schema=schema)


def _save_maps(path: Path, maps: dict[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **{name: np.asarray(m, dtype=np.float32) for name, m in maps.items()})


@contextmanager
def staged_run(scores_dir, run_id: str | None = None):
    """Yield ``(run_id, staging)``: a run is built in ``.staging-<RUN>/`` and renamed into place only
    when the block completes; on any failure the staging folder is removed (readers never see half a run)."""
    scores_dir = Path(scores_dir)
    run_id = run_id or new_run_id()
    final = scores_dir / run_id
    if final.exists():
        raise UserError(f"The run folder {final} already exists.")
    staging = scores_dir / f".staging-{run_id}"
    staging.mkdir(parents=True)
    try:
        yield run_id, staging
        faults.reached("run:staged")
        staging.rename(final)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def check_unique(scene_id: str, seen: set[str]) -> None:
    """Scene ids name heatmap files and table rows: one run may hold each only once."""
    if scene_id in seen:
        raise UserError(f"Scene id {scene_id!r} occurs twice in one run; scene ids must be unique.")
    seen.add(scene_id)


def write_run_json(folder: Path, meta: dict) -> None:
    """``run.json``, stamped with ``created_at`` (UTC)."""
    meta = {**meta, "created_at": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    (folder / "run.json").write_text(json.dumps(meta, indent=2, ensure_ascii=False, default=str) + "\n", encoding="utf-8")


def write_run(scores_dir, results: Iterable[SceneResult], *, prior_version: str, params: dict | None, source,
              run_id: str | None = None) -> Path:
    """Write scored scenes as one run under ``scores_dir`` (atomically) and return its folder.

    ``results`` may be a generator: maps are written scene by scene, tables at the end.
    ``run.json``'s ``params`` are the Scorer's parameters updated with ``params``.
    """
    with staged_run(scores_dir, run_id) as (run_id, staging):
        modes: list[str] | None = None
        tables: dict[str, _Tables] = {}
        scene_ids: list[str] = []
        seen: set[str] = set()
        all_ids_int = True
        types: list[str] = []
        scorer_params: dict = {}
        baseline = _Tables()
        baseline_mode = None
        for result in results:
            if modes is None:
                modes, types, scorer_params = list(result.modes), list(result.types), dict(result.params)
                tables = {m: _Tables() for m in modes}
            if list(result.modes) != modes:
                raise UserError(f"Scene {result.scene_id} was scored with modes {list(result.modes)}, the run with {modes}.")
            check_unique(result.scene_id, seen)
            scene_ids.append(result.scene_id)
            all_ids_int &= all(isinstance(o.id, (int, np.integer)) and not isinstance(o.id, bool) for o in result.objects)
            name = heatmap_name(result.scene_id)
            for mode in modes:
                m, where = result.modes[mode], mode_dir(staging, mode, modes[0])
                _save_maps(where / "heatmaps" / name, m.heatmaps)
                faults.reached("run:maps")
                if m.heatmaps_initial:
                    _save_maps(where / "heatmaps_initial" / name, m.heatmaps_initial)
                t = tables[mode]
                t.objects += result.object_rows(mode)
                t.scenes += result.scene_rows(mode)
                t.edges += result.edge_rows(mode)
            if result.baseline is not None:
                baseline_mode = next(iter(result.baseline.modes))
                _save_maps(staging / BASELINE / "heatmaps" / name, result.baseline.primary.heatmaps)
                baseline.objects += result.baseline.object_rows()
                baseline.scenes += result.baseline.scene_rows()
        modes = modes or list((params or {}).get("modes", []))
        id_type = pa.int64() if all_ids_int else pa.string()
        n_objects = 0
        for mode in modes:
            t = tables.get(mode, _Tables())
            where = mode_dir(staging, mode, modes[0])
            where.mkdir(parents=True, exist_ok=True)
            pq.write_table(_table(t.objects, OBJECT_COLUMNS, id_type), where / "objects.parquet")
            pq.write_table(_table(t.scenes, SCENE_COLUMNS, id_type), where / "scenes.parquet")
            pq.write_table(_table(t.edges, EDGE_COLUMNS, id_type), where / "edges.parquet")
            if mode == modes[0]:
                n_objects = len({(r["scene_id"], r["object_id"]) for r in t.objects})
        meta = {"run": run_id, "prior_version": prior_version, "params": {**scorer_params, **(params or {})},
                "source": str(source), "modes": modes, "types": types, "scenes": len(scene_ids),
                "objects": n_objects, "scene_ids": scene_ids}
        household = meta["params"].get("household")
        if household:
            meta["household"] = household["residents"]
        if meta["params"].get("detector"):     # DESIGN §6: the detector's lineage (perception)
            meta["detector"] = meta["params"]["detector"]
        if baseline_mode is not None:
            pq.write_table(_table(baseline.objects, OBJECT_COLUMNS, id_type), staging / BASELINE / "objects.parquet")
            pq.write_table(_table(baseline.scenes, SCENE_COLUMNS, id_type), staging / BASELINE / "scenes.parquet")
            meta["baseline"] = {"folder": BASELINE, "population": "all", "mode": baseline_mode}
        write_run_json(staging, meta)
    return Path(scores_dir) / run_id


@dataclass
class Run:
    """A run read back: its ``run.json`` and one mode's tables (the primary mode by default)."""

    path: Path
    meta: dict
    mode: str
    objects: pd.DataFrame
    scenes: pd.DataFrame
    edges: pd.DataFrame

    @property
    def modes(self) -> list[str]:
        return list(self.meta["modes"])

    def with_mode(self, mode: str) -> "Run":
        """The same run, seen through another of its modes."""
        return read_run(self.path, mode=mode)

    def heatmaps(self, scene_id: str, *, initial: bool = False) -> dict[str, np.ndarray]:
        """This mode's maps of one scene, one float32 H×W array per accident type."""
        folder = mode_dir(self.path, self.mode, self.modes[0]) / ("heatmaps_initial" if initial else "heatmaps")
        path = folder / heatmap_name(scene_id)
        if not path.exists():
            raise UserError(f"Run {self.meta['run']} has no {'initial ' if initial else ''}heatmaps for scene {scene_id!r} ({path}).")
        return read_maps(path)


def damaged(run_dir, problem: str) -> UserError:
    """The one sentence for a run folder that is incomplete or corrupt."""
    return UserError(f"Run {Path(run_dir)} is damaged: {problem}; score its scenes again ('homerisk score') "
                     "or remove the folder.")


def read_run_meta(run_dir) -> dict:
    """``run.json`` of a run folder, checked to be an object with a list of modes."""
    run_dir = Path(run_dir)
    meta_path = run_dir / "run.json"
    if not meta_path.is_file():
        raise UserError(f"{run_dir} is not a score run: it has no run.json.")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise damaged(run_dir, f"run.json is not readable JSON ({err})") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("modes", []), list) \
            or not all(isinstance(m, str) for m in meta.get("modes", [])):
        raise damaged(run_dir, "run.json is not a run's record (an object with a list of modes)")
    return meta


def read_run_table(path: Path) -> pd.DataFrame:
    """One Parquet table of a run; missing or unreadable is a damaged run."""
    run_dir = next((p for p in Path(path).parents if (p / "run.json").exists()), Path(path).parent)
    if not Path(path).is_file():
        raise damaged(run_dir, f"{Path(path).relative_to(run_dir)} is missing")
    try:
        return pq.read_table(path).to_pandas()
    except (OSError, pa.ArrowException) as err:
        raise damaged(run_dir, f"{Path(path).relative_to(run_dir)} cannot be read ({err})") from None


def read_maps(path: Path) -> dict[str, np.ndarray]:
    """The maps of one ``.npz`` (float32 per accident type); missing or corrupt is a damaged run."""
    run_dir = next((p for p in Path(path).parents if (p / "run.json").exists()), Path(path).parent)
    if not Path(path).is_file():
        raise damaged(run_dir, f"{Path(path).relative_to(run_dir)} is missing")
    try:
        with np.load(path) as data:
            return {k: data[k].astype(np.float32, copy=False) for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise damaged(run_dir, f"{Path(path).relative_to(run_dir)} cannot be read ({err})") from None


def read_run(run_dir, mode: str | None = None) -> Run:
    """Read a run folder written by :func:`write_run`."""
    run_dir = Path(run_dir)
    meta = read_run_meta(run_dir)
    modes = meta.get("modes") or []
    mode = mode or (modes[0] if modes else None)
    if mode not in modes:
        raise UserError(f"Run {meta.get('run')} has no mode {mode!r}; it has {', '.join(modes) or 'none'}.")
    where = mode_dir(run_dir, mode, modes[0])
    tables = {name: read_run_table(where / f"{name}.parquet") for name in ("objects", "scenes", "edges")}
    return Run(run_dir, meta, mode, tables["objects"], tables["scenes"], tables["edges"])
