"""The heatmaps' painting and σ = 3 Gaussian in compiled passes that skip what repeats.

A painted map is ``lut[ids]``: piecewise constant, with long runs of one id along rows and
columns. Three shortcuts follow, each exact because it reuses a value that the same code
computed from the same inputs:

- along a row, where all 25 taps of the row filter see one id, the output is the same sequence
  of fused multiply-adds over 25 copies of ``lut[id]``: one value per id and map, computed once
  with that code (``estimator.blur_taps``); a row whose ids equal the previous row's copies its
  row-filtered values;
- down a column, where the ids under an output block's 25 × 32 window equal those one row up,
  the block is copied from the output one row up (``COPY``);
- where every one of the 25 row-filtered rows is level over a span (all in one run's level
  stretch), the column filter's output is level there too: one sum, then a fill (``LEVEL``).

So the 25-tap sums run only near where ids change: within 12 px across a row for the row filter,
and within 12 rows down a column for the column filter (``SUM``).

:func:`blur_plan` reads the ids once per canvas (all maps of a frame share it). :func:`painted_blur`
blurs one ``lut`` with that plan, row by row through a ring of 25 row-filtered rows, like
OpenCV's ``sepFilter2D`` with reflect-101 borders.

Which pixels OpenCV rounds how (its build for this x86 machine; the tests compare against it
at every size from 1×1 to 80×80): the row filter fuses every tap for ``x < w - w % 4`` and rounds
product and sum apart beyond; the column filter fuses for ``x < w - w % 8``. The shortcuts are
taken only where both fuse; the border rows take the full sums (their windows reflect).
"""
import numpy as np
from numba import njit

from estimator.blur_taps import column_taps_25, column_taps_plain_25, row_taps_25, row_taps_plain_25
from estimator.kernels import reflect101

RADIUS = 12
TAPS = 2 * RADIUS + 1
BLOCK = 8          # the column shortcut's unit: 8 pixels of one output row
SPAN = 64          # the shortest run of blocks copied, and the shortest span of column sums
SUM, COPY, LEVEL = 0, 1, 2   # an output block's column filter: the 25-tap sums; as one row up; one sum for all


@njit(cache=True)
def _fused_widths(w):
    """The row and column filters' fused (vector) widths, as OpenCV computes them (module docstring)."""
    return w - w % 4, w - w % 8


@njit(cache=True)
def _fill(a, value):
    """``a[:] = value`` as a loop the compiler vectorises (numba's slice assignment is not)."""
    for i in range(a.size):
        a[i] = value


@njit(cache=True)
def _copy(a, b):
    """``a[:] = b`` as a loop the compiler vectorises."""
    for i in range(a.size):
        a[i] = b[i]


@njit(cache=True)
def _column_span(ring, rows, lo, hi, wc, kernel, out):
    """The fused column sums over ``[lo, hi)``, widened to ``SPAN`` pixels within ``[0, wc)``: a
    shorter loop misses the vector path (the compiler's check that ``out`` overlaps none of the
    25 ring rows outweighs it), and a pixel computed again gets the same value."""
    if hi <= lo:
        return
    if hi - lo < SPAN:
        lo = max(0, hi - SPAN)
        hi = min(wc, lo + SPAN)
    column_taps_25(ring, rows, lo, hi, kernel, out)


@njit(cache=True)
def _segments(kind, wc):
    """Each output row's ``[0, wc)`` as ``(lo, hi, kind)`` segments (``row_segments[y]:row_segments[y+1]``
    of ``segments``): runs of blocks of one kind, where a COPY or LEVEL run shorter than ``SPAN``
    pixels is summed instead (a short break costs the sums on both sides more than it saves)."""
    h, blocks = kind.shape
    segments = np.empty((h * (blocks + 1), 3), np.int64)
    row_segments = np.zeros(h + 1, np.int64)
    n = 0
    for y in range(h):
        b = 0
        while b < blocks:
            end = b + 1
            while end < blocks and kind[y, end] == kind[y, b]:
                end += 1
            k = kind[y, b] if (end - b) * BLOCK >= SPAN else SUM
            if n > row_segments[y] and segments[n - 1, 2] == SUM and k == SUM:
                segments[n - 1, 1] = end * BLOCK
            else:
                segments[n, 0], segments[n, 1], segments[n, 2] = b * BLOCK, end * BLOCK, k
                n += 1
            b = end
        if wc > blocks * BLOCK or blocks == 0:   # no blocks (a narrow image): one span of sums
            segments[n, 0], segments[n, 1], segments[n, 2] = blocks * BLOCK, wc, SUM
            n += 1
        row_segments[y + 1] = n
    return segments[:n], row_segments


@njit(cache=True)
def blur_plan(ids):
    """What repeats in an H×W map of 8-bit ids (module docstring).

    Returns ``(starts, run_ids, row_runs, present, segments, row_segments)``. Row ``v``'s runs
    are ``row_runs[v]:row_runs[v+1]`` (none for a row whose ids equal the previous row's): run
    ``k`` covers padded columns ``starts[k]`` up to the next run's start (or ``w + 24``) with id
    ``run_ids[k]``; padded column ``p`` is image column ``reflect101(p - 12)``. ``present``: the
    ids in the runs. ``segments``: how each output row's column filter goes (:func:`_segments`).
    """
    h, w = ids.shape
    r, taps, block = RADIUS, TAPS, BLOCK
    width = w + 2 * r
    chunks = (width + block - 1) // block
    wr, wc = _fused_widths(w)
    blocks = wc // block                       # block b reads padded chunks b .. b + 3
    cols = np.empty(width, np.int64)
    for p in range(width):
        cols[p] = reflect101(p - r, w)
    starts = np.empty(h * width, np.int32)
    run_ids = np.empty(h * width, np.int32)
    row_runs = np.zeros(h + 1, np.int64)
    kind = np.full((h, blocks), SUM, np.int8)
    line, above = np.zeros(chunks * block, np.uint8), np.zeros(chunks * block, np.uint8)
    words, words_above = line.view(np.uint64), above.view(np.uint64)   # a chunk of 8 ids in one compare
    same = np.zeros(chunks, np.bool_)          # this row's chunk equals the row above's
    rows_same = np.zeros(blocks, np.int64)     # for how many rows block b's window has repeated
    level = np.zeros(blocks, np.bool_)         # block b of this row lies in one run's flat stretch
    rows_level = np.zeros(blocks, np.int64)    # for how many rows it has
    n = 0
    for v in range(h):
        src = ids[v]
        _copy(line[r:r + w], src)
        for p in range(r):
            line[p], line[w + r + p] = src[cols[p]], src[cols[w + r + p]]
        repeated = v > 0
        for c in range(chunks):
            same[c] = v > 0 and words[c] == words_above[c]
            repeated &= same[c]
        if not repeated:
            last = line[0]
            starts[n], run_ids[n] = 0, last
            n += 1
            for c in range(chunks):
                if words[c] == np.uint64(last) * np.uint64(0x0101010101010101):
                    continue   # 8 more of the same id
                for p in range(c * block, min((c + 1) * block, width)):
                    if line[p] != last:
                        starts[n], run_ids[n], last = p, line[p], line[p]
                        n += 1
            _fill(level, False)
            for k in range(row_runs[v], n):
                end = starts[k + 1] if k + 1 < n else width
                for b in range((starts[k] + block - 1) // block, min(min(end - 2 * r, wr) // block, blocks)):
                    level[b] = True   # its 8 row sums see only run k
        row_runs[v + 1] = n
        for b in range(blocks):   # branch-free, so that it vectorises
            rows_same[b] = (rows_same[b] + 1) * (same[b] & same[b + 1] & same[b + 2] & same[b + 3])
            rows_level[b] = (rows_level[b] + 1) * level[b]
        if v >= 2 * r:   # output row v - 12, whose window rows v - 24 .. v do not reflect
            out = kind[v - r]
            for b in range(blocks):   # COPY: rows v - 25 .. v alike (so v > 24), as one row up
                out[b] = COPY if rows_same[b] >= taps else LEVEL if rows_level[b] >= taps else SUM
        line, above, words, words_above = above, line, words_above, words
    segments, row_segments = _segments(kind, wc)
    return starts[:n], run_ids[:n], row_runs, np.unique(run_ids[:n]), segments, row_segments


@njit(cache=True)
def painted_blur(plan, lut, kernel, out):
    """``out`` (H×W float32) = the 25-tap separable filter ``kernel`` of ``lut[ids]`` (reflect-101),
    with ``plan = blur_plan(ids)``; bit for bit OpenCV's ``sepFilter2D`` (module docstring)."""
    starts, run_ids, row_runs, present, segments, row_segments = plan
    h, w = out.shape
    r, taps, block = RADIUS, TAPS, BLOCK
    width = w + 2 * r
    wr, wc = _fused_widths(w)
    flat = np.zeros(lut.size, np.float32)      # the row filter's output over 25 pixels of one id
    copies = np.empty(taps, np.float32)
    for i in present:
        copies[:] = lut[i]
        row_taps_25(copies, 0, 1, kernel, flat[i:])
    ring = np.empty((taps, w), np.float32)
    pad = np.empty(width, np.float32)
    rows = np.empty(taps, np.int64)
    done = 0
    for y in range(h):
        while done <= min(y + r, h - 1):   # row-filter the rows that output row y needs
            line = ring[done % taps]
            if row_runs[done] == row_runs[done + 1]:   # the ids of the row above
                _copy(line, ring[(done - 1) % taps])
            else:
                x = 0
                for k in range(row_runs[done], row_runs[done + 1]):
                    start = starts[k]
                    end = starts[k + 1] if k + 1 < row_runs[done + 1] else width
                    i = run_ids[k]
                    _fill(pad[start:end], lut[i])
                    stop = min(end - 2 * r, wr)
                    if stop > start:   # [start, stop) sees only this run
                        row_taps_25(pad, x, start, kernel, line)
                        _fill(line[start:stop], flat[i])
                        x = stop
                row_taps_25(pad, x, wr, kernel, line)
                if w > wr:
                    row_taps_plain_25(pad, wr, w, kernel, line)
            done += 1
        for i in range(taps):
            rows[i] = reflect101(y - r + i, h) % taps
        target = out[y]
        for g in range(row_segments[y], row_segments[y + 1]):
            lo, hi, k = segments[g]
            if k == COPY:
                _copy(target[lo:hi], out[y - 1, lo:hi])
            elif k == LEVEL:   # every ring row is level over [lo, hi): so is the output
                column_taps_25(ring, rows, lo, lo + 1, kernel, target)
                _fill(target[lo + 1:hi], target[lo])
            else:
                _column_span(ring, rows, lo, hi, wc, kernel, target)
        if w > wc:
            column_taps_plain_25(ring, rows, wc, w, kernel, target)
    return out
