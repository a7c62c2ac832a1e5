"""The real NYU frames for the scoring workload (``../shared/data/nyu/frames``, repository-relative)."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FRAMES = ROOT.parent / "shared" / "data" / "nyu" / "frames"


def frames(folder: Path = FRAMES) -> tuple[list, str]:
    """Every frame folder under ``folder``, loaded (``estimator.frames.load_frame_folder``, filled
    depth, their own labels), and a sentence saying where they came from, or, when the folder
    is absent or empty, ``([], why)``: nothing stands in for them."""
    from estimator.frames import load_frame_folder

    folders = sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []
    if not folders:
        return [], f"absent: {folder} not found, so the real-frame figures are not measured"
    scenes = [load_frame_folder(p) for p in folders]
    shapes = ", ".join(f"{p.name} ({s.width}x{s.height}, {len(s.objects)} objects)" for p, s in zip(folders, scenes))
    return scenes, f"real NYU frames in ../shared/data/nyu/frames: {shapes}"
