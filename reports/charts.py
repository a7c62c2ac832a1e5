"""Pictures for the reports, drawn with matplotlib (Agg) and returned as PNG bytes."""
from __future__ import annotations

import io
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

TYPE_COLOURS = {"cut": "#4c72b0", "fire": "#dd5533", "fall": "#55a868"}
HEAT = plt.get_cmap("jet")       # red = high, blue = low (DESIGN §1)
DPI = 96


def _colour(kind: str, i: int) -> str:
    return TYPE_COLOURS.get(kind, plt.get_cmap("tab10")(i % 10))


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def bar_panels(panels: dict[str, list[tuple[str, float]]], xlabel: str, title: str) -> bytes:
    """One horizontal bar chart per accident type (``panels[type] = [(name, value), ...]``, best first)."""
    kinds = list(panels)
    rows = max((len(v) for v in panels.values()), default=1)
    fig, axes = plt.subplots(1, max(len(kinds), 1), figsize=(4.2 * max(len(kinds), 1), 0.32 * rows + 1.3), squeeze=False)
    for i, (ax, kind) in enumerate(zip(axes[0], kinds)):
        items = panels[kind][::-1]
        names = [n for n, _ in items]
        values = [v for _, v in items]
        ax.barh(range(len(items)), values, color=_colour(kind, i))
        ax.set_yticks(range(len(items)), names, fontsize=8)
        ax.set_xlim(0, max([1e-9, *values]) * 1.15)
        ax.set_title(kind, fontsize=11)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
        for spine in ("top", "right"):
            ax.spines[spine].set_visible(False)
        if not items:
            ax.text(0.5, 0.5, "nothing kept", ha="center", va="center", transform=ax.transAxes, color="grey")
    fig.suptitle(title, fontsize=12)
    fig.tight_layout()
    return _png(fig)


def overlay(rgb: np.ndarray | None, heat: np.ndarray, alpha: float = 0.55) -> np.ndarray:
    """The heatmap in jet colours blended over the RGB picture (over black when there is none)."""
    colours = HEAT(np.clip(heat, 0.0, 1.0))[..., :3]
    if rgb is None or rgb.shape[:2] != heat.shape:
        return colours
    base = rgb.astype(np.float32) / 255.0
    return (1 - alpha) * base + alpha * colours


def scene_grid(scene_id: str, rgb: np.ndarray | None, before: dict[str, np.ndarray] | None,
               after: dict[str, np.ndarray], types: Sequence[str], mode: str,
               human: np.ndarray | None = None, human_title: str = "", boxes: Sequence[tuple] = ()) -> bytes:
    """Left column: the RGB (with object labels) over the human map; then per type, before over after."""
    cols = 1 + len(types)
    fig, axes = plt.subplots(2, cols, figsize=(2.9 * cols, 4.6), squeeze=False)
    shape = next(iter(after.values())).shape
    top = axes[0][0]
    top.imshow(rgb if rgb is not None else np.zeros((*shape, 3), np.uint8))
    top.set_title(f"{scene_id}" if rgb is not None else f"{scene_id} (no RGB)", fontsize=9)
    for label, (x0, y0, x1, y1) in boxes:
        top.text((x0 + x1) / 2, (y0 + y1) / 2, label, fontsize=6, ha="center", va="center", color="white",
                 bbox={"facecolor": "black", "alpha": 0.55, "pad": 1, "edgecolor": "none"})
    if human is not None:
        axes[1][0].imshow(overlay(rgb, human))
        axes[1][0].set_title(human_title or "human map", fontsize=9)
    else:
        axes[1][0].text(0.5, 0.5, "no annotation", ha="center", va="center", color="grey", fontsize=9)
    for j, kind in enumerate(types, start=1):
        for i, (stage, maps) in enumerate((("before", before), (f"after ({mode})", after))):
            ax = axes[i][j]
            if maps and kind in maps:
                ax.imshow(overlay(rgb, maps[kind]))
                ax.set_title(f"{kind} — {stage}", fontsize=9)
            else:
                ax.text(0.5, 0.5, f"{kind} — {stage}: no map", ha="center", va="center", color="grey", fontsize=8)
    for ax in axes.flat:
        ax.set_xticks([]); ax.set_yticks([])
    fig.tight_layout()
    return _png(fig)


def confusion_panels(panels: list[tuple[str, list[str], list[list[int]]]], title: str,
                     row_label: str = "human", col_label: str = "predicted") -> bytes:
    """Confusion matrices side by side: ``(title, labels, matrix)`` each, counts written in the cells."""
    fig, axes = plt.subplots(1, len(panels), figsize=(2.9 * len(panels), 3.0), squeeze=False)
    for ax, (name, labels, matrix) in zip(axes[0], panels):
        m = np.asarray(matrix, dtype=float)
        ax.imshow(m, cmap="Blues", vmin=0, vmax=max(m.max(), 1))
        for (i, j), v in np.ndenumerate(m):
            ax.text(j, i, int(v), ha="center", va="center", fontsize=9,
                    color="white" if v > 0.6 * max(m.max(), 1) else "black")
        ax.set_xticks(range(len(labels)), labels, fontsize=7)
        ax.set_yticks(range(len(labels)), labels, fontsize=7)
        ax.set_xlabel(col_label, fontsize=8); ax.set_ylabel(row_label, fontsize=8)
        ax.set_title(name, fontsize=9)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _png(fig)


def roc_chart(curves: dict[str, dict]) -> bytes:
    """ROC curves, one per mode (``{"fpr": [...], "tpr": [...], "auc": x}``)."""
    fig, ax = plt.subplots(figsize=(4.2, 4.0))
    ax.plot([0, 1], [0, 1], color="lightgrey", linestyle="--", linewidth=1)
    for name, curve in curves.items():
        auc = curve.get("auc")
        ax.step(curve["fpr"], curve["tpr"], where="post",
                label=f"{name} (AUC {auc:.2f})" if auc is not None else name)
    ax.set_xlabel("false positive rate"); ax.set_ylabel("true positive rate")
    ax.set_xlim(0, 1); ax.set_ylim(0, 1.02)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("scene decision over the threshold", fontsize=10)
    fig.tight_layout()
    return _png(fig)
