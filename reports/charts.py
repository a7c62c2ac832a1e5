"""Pictures for the reports, drawn with matplotlib (Agg) and returned as PNG bytes."""
from __future__ import annotations

import io
from typing import Sequence

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

TYPE_COLOURS = {"cut": "#4c72b0", "fire": "#dd5533", "fall": "#55a868"}
DPI = 96


def _colour(kind: str, i: int) -> str:
    return TYPE_COLOURS.get(kind, plt.get_cmap("tab10")(i % 10))


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    return buf.getvalue()


EXCLUDED_COLOUR = "#c4c8cf"


def bar_panels(panels: dict[str, list[tuple]], xlabel: str, title: str) -> bytes:
    """One horizontal bar chart per accident type (``panels[type] = [(name, value), ...]``, best first).
    An item ``(name, value, True)`` is an excluded object: a grey hatched bar, its name marked."""
    kinds = list(panels)
    rows = max((len(v) for v in panels.values()), default=1)
    marked = any(len(item) > 2 and item[2] for items in panels.values() for item in items)
    fig, axes = plt.subplots(1, max(len(kinds), 1), figsize=(4.2 * max(len(kinds), 1), 0.32 * rows + 1.3 + 0.3 * marked),
                             squeeze=False)
    for i, (ax, kind) in enumerate(zip(axes[0], kinds)):
        items = panels[kind][::-1]
        names = [f"{item[0]} (excluded)" if len(item) > 2 and item[2] else item[0] for item in items]
        values = [item[1] for item in items]
        grey = [len(item) > 2 and bool(item[2]) for item in items]
        bars = ax.barh(range(len(items)), values, color=[EXCLUDED_COLOUR if g else _colour(kind, i) for g in grey])
        for bar, g in zip(bars, grey):
            if g:
                bar.set_hatch("///")
                bar.set_edgecolor("#8a909b")
        ax.set_yticks(range(len(items)), names, fontsize=8)
        for label, g in zip(ax.get_yticklabels(), grey):
            if g:
                label.set_color("#6b7280")
        ax.set_xlim(0, max([1e-9, *values]) * 1.15)
        ax.set_title(kind, fontsize=11)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
        for spine in ("top", "right"):
            ax.spines[spine].set_visible(False)
        if not items:
            ax.text(0.5, 0.5, "nothing to show", ha="center", va="center", transform=ax.transAxes, color="grey")
    fig.suptitle(title, fontsize=12)
    if marked:
        fig.text(0.5, 0.01, "grey hatched bars: excluded objects (e.g. share below min_share), kept in the prior "
                 "but not propagated", ha="center", va="bottom", fontsize=8, color="#4b5563")
        fig.tight_layout(rect=(0, 0.05, 1, 1))
    else:
        fig.tight_layout()
    return _png(fig)


def calibration_chart(panels: dict[str, dict[str, list[dict]]], chosen: dict[str, str] | None = None,
                      baselines=()) -> bytes:
    """Predicted vs observed rate per bin, one line per mode, with the diagonal of perfect calibration:
    ``panels[title][mode] = [{"mean_predicted", "observed", "cases"}, ...]`` (``priors evaluate``)."""
    return _png(calibration_figure(panels, chosen, baselines))


def calibration_figure(panels: dict[str, dict[str, list[dict]]], chosen: dict[str, str] | None = None, baselines=()):
    """:func:`calibration_chart`'s figure, each panel's legend beside its axes."""
    chosen = chosen or {}
    titles = list(panels)
    fig, axes = plt.subplots(1, max(len(titles), 1), figsize=(7.4 * max(len(titles), 1), 4.6), squeeze=False)
    for ax, title in zip(axes[0], titles):
        ax.plot([0, 1], [0, 1], color="#9aa0a6", linestyle="--", linewidth=1, label="perfect calibration")
        for i, (mode, bins) in enumerate(panels[title].items()):
            if not bins:
                continue
            x = [b["mean_predicted"] for b in bins]
            y = [b["observed"] for b in bins]
            mine = mode == chosen.get(title)
            ax.plot(x, y, marker="o", markersize=4 if mine else 3, linewidth=2.4 if mine else 1.2,
                    linestyle=":" if mode in baselines else "-", color=plt.get_cmap("tab10")(i % 10),
                    label=f"{mode} (this version)" if mine else (f"{mode} (baseline)" if mode in baselines else mode))
        ax.set_xlim(0, 1); ax.set_ylim(0, 1)
        ax.set_xlabel("mean predicted probability in the bin", fontsize=8)
        ax.set_ylabel("observed rate of the type", fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,   # beside the
                  frameon=False)                                                              # lines, not on them
        for spine in ("top", "right"):
            ax.spines[spine].set_visible(False)
    fig.suptitle("Calibration of held-out predictions (all accident types pooled, ten bins)", fontsize=11)
    fig.tight_layout()
    return fig


PANEL = (320, 240)          # width, height of one scene panel (half the NYU frame)
TITLE_PX = 24
FONT = cv2.FONT_HERSHEY_SIMPLEX


from estimator.heatmaps import jet as _jet  # noqa: E402  (one colour map for every picture)
from estimator.scale_bar import STRIP_PX, scale_bar  # noqa: E402


def overlay(rgb: np.ndarray | None, heat: np.ndarray, alpha: float = 0.55) -> np.ndarray:
    """The heatmap in jet colours blended over the RGB picture (the colours alone when there is none)."""
    colours = _jet(heat)
    if rgb is None or rgb.shape[:2] != heat.shape:
        return colours
    return cv2.addWeighted(rgb.astype(np.uint8), 1 - alpha, colours, alpha, 0.0)


def _panel(image: np.ndarray | None, title: str, note: str = "") -> np.ndarray:
    """One titled tile of the scene grid (RGB uint8)."""
    w, h = PANEL
    tile = np.full((h + TITLE_PX, w, 3), 255, np.uint8)
    if image is not None:
        tile[TITLE_PX:] = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    else:
        tile[TITLE_PX:] = 238
        cv2.putText(tile, note or "no map", (12, TITLE_PX + h // 2), FONT, 0.5, (120, 120, 120), 1, cv2.LINE_AA)
    cv2.putText(tile, title[:44], (6, 17), FONT, 0.48, (29, 35, 48), 1, cv2.LINE_AA)
    return tile


LABEL_SCALE = 0.38


def label_places(boxes, scale: tuple[float, float], size: tuple[int, int]) -> list[tuple[str, tuple[int, int, int, int]]]:
    """Where each object's name goes on a picture of ``size`` (w, h): ``(label, (x0, y0, x1, y1))``,
    the name's box centred on the object's box, moved inside the picture and, when it would cover a
    name placed before, to the nearest free place above or below (one line at a time); a name with no
    free place within six lines is left out rather than drawn over another."""
    w, h = size
    placed: list[tuple[str, tuple[int, int, int, int]]] = []
    for label, (x0, y0, x1, y1) in boxes:
        (tw, th), _ = cv2.getTextSize(label, FONT, LABEL_SCALE, 1)
        bw, bh = min(tw + 4, w), th + 6
        cx, cy = (x0 + x1) / 2 * scale[0], (y0 + y1) / 2 * scale[1]
        left = int(min(max(cx - bw / 2, 0), w - bw))
        for step in (0, 1, -1, 2, -2, 3, -3, 4, -4, 5, -5, 6, -6):
            top = int(min(max(cy - bh / 2 + step * (bh + 1), 0), h - bh))
            rect = (left, top, left + bw, top + bh)
            if not any(_overlap(rect, other) for _, other in placed):
                placed.append((label, rect))
                break
    return placed


def _overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _labels(image: np.ndarray, boxes, scale: tuple[float, float]) -> np.ndarray:
    out = image.copy()
    for label, (x0, y0, x1, y1) in label_places(boxes, scale, (out.shape[1], out.shape[0])):
        cv2.rectangle(out, (x0, y0), (x1 - 1, y1 - 1), (0, 0, 0), -1)
        cv2.putText(out, label, (x0 + 2, y1 - 4), FONT, LABEL_SCALE, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def _detection_boxes(image: np.ndarray, detections, scale: tuple[float, float]) -> np.ndarray:
    """A detector's boxes, each with its class and score above its top-left corner (green: it became or
    joined an object; grey: unmapped or covered)."""
    out = image.copy()
    for label, fate, (x0, y0, x1, y1) in detections:
        colour = (40, 200, 40) if fate in ("object", "merged") else (150, 150, 150)
        p0, p1 = (int(x0 * scale[0]), int(y0 * scale[1])), (int(x1 * scale[0]) - 1, int(y1 * scale[1]) - 1)
        cv2.rectangle(out, p0, p1, colour, 1)
        (tw, th), _ = cv2.getTextSize(label, FONT, 0.34, 1)
        ty = max(th + 2, p0[1] - 2)
        cv2.rectangle(out, (p0[0], ty - th - 2), (p0[0] + tw + 2, ty + 2), colour, -1)
        cv2.putText(out, label, (p0[0] + 1, ty), FONT, 0.34, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def _legend(width: int) -> np.ndarray:
    bar = np.full((30, width, 3), 255, np.uint8)
    ramp = _jet(np.tile(np.linspace(0, 1, 200, dtype=np.float32), (10, 1)))
    bar[10:20, 70:270] = ramp
    cv2.putText(bar, "low risk", (4, 19), FONT, 0.4, (60, 60, 60), 1, cv2.LINE_AA)
    cv2.putText(bar, "high risk", (276, 19), FONT, 0.4, (60, 60, 60), 1, cv2.LINE_AA)
    return bar


def _letterbox(image: np.ndarray, size: tuple[int, int] = PANEL) -> tuple[np.ndarray, float]:
    """``image`` scaled to fit ``size`` (width, height) without distortion, on white, and the scale."""
    w, h = size
    scale = min(w / image.shape[1], h / image.shape[0])
    small = cv2.resize(image, (max(1, int(image.shape[1] * scale)), max(1, int(image.shape[0] * scale))),
                       interpolation=cv2.INTER_NEAREST if scale >= 1 else cv2.INTER_AREA)
    out = np.full((h, w, 3), 255, np.uint8)
    y, x = (h - small.shape[0]) // 2, (w - small.shape[1]) // 2
    out[y:y + small.shape[0], x:x + small.shape[1]] = small
    return out, scale


def topdown_panel(picture: np.ndarray, px_per_m: float) -> np.ndarray:
    """A top-down picture (``px_per_m`` pixels per metre) fitted into one panel above a scale bar in
    metres, drawn at the fitted picture's own pixels per metre (``estimator.scale_bar``)."""
    w, h = PANEL
    fitted, scale = _letterbox(picture, (w, h - STRIP_PX))
    return np.vstack([fitted, scale_bar(px_per_m * scale, w)])


def scene_grid(scene_id: str, rgb: np.ndarray | None, before: dict[str, np.ndarray] | None,
               afters: dict[str, dict[str, np.ndarray] | None], types: Sequence[str],
               human: np.ndarray | None = None, human_title: str = "", boxes: Sequence[tuple] = (),
               topdown: dict[str, np.ndarray] | None = None, detections: Sequence[tuple] | None = None,
               topdown_px_per_m: float | None = None) -> bytes:
    """A JPEG. Left column: the RGB (with object labels, or ``detections`` as boxes: ``(label, fate, box)``)
    over the human map; then per type a column with
    the map before propagation on top and, below it, the map after propagation in each mode (and,
    with ``topdown``, the primary map seen from above on the floor: ``navigation.preview.topdown``,
    ``topdown_px_per_m`` pixels per metre, with a scale bar).

    Composed with OpenCV (a few ms a scene, against ~1 s with matplotlib) at half resolution."""
    primary = next(m for m in afters.values() if m)
    shape = next(iter(primary.values())).shape
    base = rgb if rgb is not None and rgb.shape[:2] == shape else None
    small = None if base is None else cv2.resize(base, PANEL, interpolation=cv2.INTER_AREA)
    scale = (PANEL[0] / shape[1], PANEL[1] / shape[0])
    if small is not None:
        marked = _detection_boxes(small, detections, scale) if detections is not None else _labels(small, boxes, scale)
        first = _panel(marked, f"{scene_id}: RGB" + (" and detections" if detections is not None else ""))
    else:
        first = _panel(None, f"{scene_id}", "no RGB available")
    second = (_panel(overlay(small, cv2.resize(human, PANEL, interpolation=cv2.INTER_AREA)), human_title or "human map")
              if human is not None else _panel(None, "human map", "no annotation"))
    blank = np.full_like(first, 255)
    columns = [np.vstack([first, second] + [blank] * (len(afters) - 1 + bool(topdown)))]
    for kind in types:
        cells = []
        for stage, maps in (("before", before), *((f"after ({mode})", maps) for mode, maps in afters.items())):
            if maps and kind in maps:
                heat = cv2.resize(maps[kind].astype(np.float32), PANEL, interpolation=cv2.INTER_AREA)
                cells.append(_panel(overlay(small, heat), f"{kind} - {stage}"))
            else:
                cells.append(_panel(None, f"{kind} - {stage}", "no map"))
        if topdown:
            top = None if kind not in topdown else (topdown_panel(topdown[kind], topdown_px_per_m) if topdown_px_per_m
                                                    else _letterbox(topdown[kind])[0])
            cells.append(_panel(top,
                                f"{kind} - top-down ({next(iter(afters))})", "no floor map"))
        columns.append(np.vstack(cells))
    return _grid_jpeg(columns)


def confusion_panels(rows: dict[str, list[tuple[str, list[str], list[list[int]]]]],
                     row_label: str = "human", col_label: str = "predicted") -> bytes:
    """Confusion matrices, one row of panels per mode: ``rows[mode] = [(title, labels, matrix), ...]``."""
    modes = list(rows)
    cols = max(len(v) for v in rows.values())
    fig, axes = plt.subplots(len(modes), cols, figsize=(2.6 * cols, 2.75 * len(modes)), squeeze=False)
    for r, mode in enumerate(modes):
        for c in range(cols):
            ax = axes[r][c]
            if c >= len(rows[mode]):
                ax.axis("off")
                continue
            name, labels, matrix = rows[mode][c]
            m = np.asarray(matrix, dtype=float)
            top = max(m.max(), 1)
            ax.imshow(m, cmap="Blues", vmin=0, vmax=top)
            for (i, j), v in np.ndenumerate(m):
                ax.text(j, i, int(v), ha="center", va="center", fontsize=9, color="white" if v > 0.6 * top else "black")
            ax.set_xticks(range(len(labels)), labels, fontsize=7)
            ax.set_yticks(range(len(labels)), labels, fontsize=7)
            ax.set_xlabel(col_label, fontsize=7, labelpad=1)
            ax.set_ylabel(f"{mode}\n{row_label}" if c == 0 else row_label, fontsize=8 if c == 0 else 7)
            ax.set_title(name, fontsize=8.5)
    fig.subplots_adjust(left=0.07, right=0.99, top=0.93, bottom=0.08, wspace=0.45, hspace=0.45)
    return _png(fig)


def roc_chart(curves: dict[str, dict]) -> bytes:
    """ROC curves, one per mode (``{"fpr": [...], "tpr": [...], "auc": x}``)."""
    fig, ax = plt.subplots(figsize=(4.2, 4.0))
    ax.plot([0, 1], [0, 1], color="lightgrey", linestyle="--", linewidth=1)
    for name, curve in curves.items():
        auc = curve.get("auc")
        ax.plot(curve["fpr"], curve["tpr"], marker="o", markersize=3,   # straight segments: ties count half
                label=f"{name} (AUC {auc:.2f})" if auc is not None else name)
    ax.set_xlabel("false positive rate"); ax.set_ylabel("true positive rate")
    ax.set_xlim(0, 1); ax.set_ylim(0, 1.02)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("scene decision over the threshold", fontsize=10)
    fig.tight_layout()
    return _png(fig)


def comparison_grid(scene_id: str, rgb: np.ndarray | None, rows: dict[str, dict[str, np.ndarray] | None],
                    types: Sequence[str], boxes: Sequence[tuple] = ()) -> bytes:
    """A JPEG: the RGB (with labels) on the left, then per type a column with one map per entry of
    ``rows`` (title → maps), top to bottom — e.g. population ``all`` above the household's maps."""
    shape = next(iter(next(m for m in rows.values() if m).values())).shape
    small = cv2.resize(rgb, PANEL, interpolation=cv2.INTER_AREA) if rgb is not None and rgb.shape[:2] == shape else None
    scale = (PANEL[0] / shape[1], PANEL[1] / shape[0])
    first = _panel(_labels(small, boxes, scale), f"{scene_id}: RGB") if small is not None else \
        _panel(None, scene_id, "no RGB available")
    columns = [np.vstack([first] + [np.full_like(first, 255)] * (len(rows) - 1))]
    for kind in types:
        cells = []
        for title, maps in rows.items():
            if maps and kind in maps:
                heat = cv2.resize(maps[kind].astype(np.float32), PANEL, interpolation=cv2.INTER_AREA)
                cells.append(_panel(overlay(small, heat), f"{kind} - {title}"))
            else:
                cells.append(_panel(None, f"{kind} - {title}", "no map"))
        columns.append(np.vstack(cells))
    return _grid_jpeg(columns)


def _grid_jpeg(columns: list[np.ndarray]) -> bytes:
    """Picture columns side by side with the colour legend below, as JPEG (a photo: ~5× smaller
    than PNG here, which keeps the self-contained HTML light)."""
    gap = np.full((columns[0].shape[0], 6, 3), 255, np.uint8)
    grid = np.hstack([c for col in columns for c in (col, gap)][:-1])
    grid = np.vstack([grid, _legend(grid.shape[1])])
    ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(grid, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])
    return jpeg.tobytes()
