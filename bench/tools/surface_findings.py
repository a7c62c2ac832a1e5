"""Where the maps put their risk: the share of each type's map mass on surfaces and the objects
under the hottest pixels, before (surfaces painted, one threshold 0.5) and after (the defaults:
surfaces as context, per-type thresholds from the prior). The figures of docs/estimator.md
("Surfaces") and of issue 15's note::

    python -m bench.tools.surface_findings ../shared/data/nyu/frames --priors $HOME/priors [--prior V] [--json]

For every scene, mode and type: ``surface_share`` = Σ map over the pixels of surface objects /
Σ map; ``top`` = the five objects with the highest map value on their own pixels (label, role,
that value), hottest first; the scene's decision (``max_risk``, ``threshold``, ``risky``).
"""
from __future__ import annotations

import argparse
import json

import numpy as np
from scipy import ndimage

SETTINGS = {"before": {"surfaces": "paint", "threshold": 0.5}, "after": {}}


def scene_figures(scene, result, top: int = 5) -> dict:
    """Per mode and type: surface share of the map mass, the ``top`` objects, the decision."""
    inst = scene.instance_map
    n = len(scene.objects)
    surface_ids = [k + 1 for k in range(n) if result.role(k) == "surface"]
    on_surface = np.isin(inst, surface_ids) if surface_ids else np.zeros(inst.shape, bool)
    out = {}
    for mode, m in result.modes.items():
        out[mode] = {}
        for name in result.types:
            heat = m.heatmaps[name].astype(np.float64)
            total = heat.sum()
            peaks = ndimage.maximum(heat, labels=inst, index=np.arange(1, n + 1)) if n else np.zeros(0)
            order = np.argsort(-np.asarray(peaks), kind="stable")[:top]
            out[mode][name] = {
                "surface_share": float(heat[on_surface].sum() / total) if total > 0 else None,
                "top": [{"label": scene.objects[k].label, "role": result.role(int(k)), "value": round(float(peaks[k]), 4)}
                        for k in order if peaks[k] > 0],
                "max_risk": round(float(m.max_risk[name]), 4), "threshold": round(float(result.threshold[name]), 4),
                "risky": bool(m.risky[name]),
            }
    return out


def findings(source, priors_dir, prior: str = "latest", frames=None, classes=None) -> dict:
    from estimator.scoring import Scorer
    from estimator.sources import load_scenes
    from priors.store import PriorStore

    version = PriorStore(priors_dir).load(prior)
    options = {"classes": classes} if classes else {}
    scenes = list(load_scenes(source, frames, **options))
    out = {"prior_version": version.version, "settings": SETTINGS, "scenes": {}}
    for setting, keywords in SETTINGS.items():
        scorer = Scorer(version, **keywords)
        for scene in scenes:
            out["scenes"].setdefault(scene.scene_id, {})[setting] = scene_figures(scene, scorer.score(scene))
    return out


def render(out: dict) -> str:
    lines = [f"prior {out['prior_version']}; before = {out['settings']['before']}, after = defaults"]
    for sid, by_setting in out["scenes"].items():
        for setting, modes in by_setting.items():
            for mode, per_type in modes.items():
                for name, f in per_type.items():
                    share = "n/a" if f["surface_share"] is None else f"{f['surface_share']:.1%}"
                    top = ", ".join(f"{t['label']}{'*' if t['role'] == 'surface' else ''} {t['value']:.3f}" for t in f["top"])
                    lines.append(f"{sid} {setting:6} {mode:6} {name:4}: on surfaces {share:>6}; "
                                 f"max {f['max_risk']:.3f} vs {f['threshold']:.3f} {'RISKY' if f['risky'] else 'safe '}; top: {top}")
    lines.append("(* = surface)")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source")
    ap.add_argument("--priors", required=True, help="the priors folder ($HOME/priors)")
    ap.add_argument("--prior", default="latest")
    ap.add_argument("--frames", default=None)
    ap.add_argument("--classes", default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    out = findings(args.source, args.priors, args.prior, args.frames, args.classes)
    print(json.dumps(out) if args.json else render(out))


if __name__ == "__main__":
    main()
