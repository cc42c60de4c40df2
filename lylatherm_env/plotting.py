"""The environment's ``rgb_array`` frame, rasterised with NumPy.

A frame shows the recent control intervals in three stacked panels: ``rms |e|`` (log scale),
the applied ``kT`` and the mean temperature ``T`` (log scale), each labelled with its latest
value and its range, over the time axis. It is drawn straight into a ``uint8`` array (a 3x5
pixel font, lines sampled per pixel), so a frame takes about a millisecond instead of the
0.15-0.19 s a matplotlib figure took, and a 300-step episode video renders in well under a
second.
"""

from __future__ import annotations

import math

import numpy as np

#: Frame size (height, width), as the matplotlib frame had (6 x 4.5 in at 80 dpi).
FRAME_SHAPE = (360, 480)

#: The panels: ``(history column, label, log scale, colour)``.
PANELS = ((1, "rms|e|", True, (31, 119, 180)), (2, "kT", False, (214, 39, 40)),
          (3, "T", True, (44, 160, 44)))

_INK = (40, 40, 40)
_GRID = (225, 225, 225)
_FRAME = (150, 150, 150)
_MARGIN_LEFT, _MARGIN_RIGHT, _MARGIN_TOP, _GAP, _MARGIN_BOTTOM = 12, 12, 22, 26, 24

#: A 3x5 pixel font: each glyph is five rows of three bits.
_FONT = {
    "0": "111 101 101 101 111", "1": "010 110 010 010 111", "2": "111 001 111 100 111",
    "3": "111 001 111 001 111", "4": "101 101 111 001 001", "5": "111 100 111 001 111",
    "6": "111 100 111 101 111", "7": "111 001 010 010 010", "8": "111 101 111 101 111",
    "9": "111 101 111 001 111", ".": "000 000 000 000 010", "-": "000 000 111 000 000",
    "+": "000 010 111 010 000", "e": "000 111 111 100 111", "r": "000 110 101 100 100",
    "m": "000 111 111 101 101", "s": "000 111 110 011 111", "|": "010 010 010 010 010",
    "k": "100 101 110 101 101", "T": "111 010 010 010 010", "t": "010 111 010 010 011",
    "=": "000 111 000 111 000", "[": "110 100 100 100 110", "]": "011 001 001 001 011",
    ",": "000 000 000 010 100", " ": "000 000 000 000 000", "(": "010 100 100 100 010",
    ")": "010 001 001 001 010", "n": "000 110 101 101 101", "a": "000 011 101 101 011",
}
_GLYPHS = {c: np.array([[b == "1" for b in row] for row in rows.split()], bool) for c, rows in _FONT.items()}


def _text(frame: np.ndarray, x: int, y: int, text: str, scale: int = 2, colour: tuple[int, int, int] = _INK) -> None:
    """Writes ``text`` with its top left corner at ``(x, y)``; unknown characters are blank."""
    for char in text:
        glyph = _GLYPHS.get(char, _GLYPHS[" "])
        big = np.kron(glyph, np.ones((scale, scale), bool))
        h, w = big.shape
        region = frame[y:y + h, x:x + w]
        region[big[:region.shape[0], :region.shape[1]]] = colour
        x += w + scale


def _line(frame: np.ndarray, xs: np.ndarray, ys: np.ndarray, colour: tuple[int, int, int]) -> None:
    """A two-pixel polyline through the points, sampled once per pixel of each segment."""
    if len(xs) == 1:
        xs, ys = np.repeat(xs, 2), np.repeat(ys, 2)
    lengths = np.maximum(np.abs(np.diff(xs)), np.abs(np.diff(ys))).astype(int) + 1
    start = np.repeat(np.arange(len(lengths)), lengths)
    offsets = np.arange(int(lengths.sum())) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    fraction = offsets / np.maximum(lengths - 1, 1)[start]
    px = np.rint(xs[start] + fraction * (xs[start + 1] - xs[start])).astype(int)
    py = np.rint(ys[start] + fraction * (ys[start + 1] - ys[start])).astype(int)
    height, width = frame.shape[:2]
    for dy in (0, 1):
        inside = (py + dy >= 0) & (py + dy < height) & (px >= 0) & (px < width)
        frame[py[inside] + dy, px[inside]] = colour


def _number(value: float) -> str:
    """A short label: ``1.23e-02``, ``0.310``, ``12.3``."""
    if not math.isfinite(value):
        return "-"
    if value != 0.0 and not 0.01 <= abs(value) < 1000.0:
        return f"{value:.2e}"
    return f"{value:.3g}"


def render_history(history: list[tuple[float, float, float, float]]) -> np.ndarray:
    """An RGB frame (360 x 480 x 3, uint8) of recent ``(t, rms|e|, kT, mean T)`` per interval."""
    height, width = FRAME_SHAPE
    frame = np.full((height, width, 3), 255, np.uint8)
    data = np.array(history, dtype=float).reshape(-1, 4)
    panel_height = (height - _MARGIN_TOP - _MARGIN_BOTTOM - _GAP * (len(PANELS) - 1)) // len(PANELS)
    left, right = _MARGIN_LEFT, width - _MARGIN_RIGHT
    t = data[:, 0]
    t_low, t_high = (t.min(), t.max()) if len(t) else (0.0, 1.0)
    t_span = t_high - t_low if t_high > t_low else 1.0
    for k, (column, label, log, colour) in enumerate(PANELS):
        top = _MARGIN_TOP + k * (panel_height + _GAP)
        bottom = top + panel_height
        for y in np.linspace(top, bottom, 5).astype(int):
            frame[y, left:right] = _GRID
        frame[top, left:right] = frame[bottom, left:right] = _FRAME
        frame[top:bottom + 1, left] = frame[top:bottom + 1, right - 1] = _FRAME
        values = data[:, column]
        finite = np.isfinite(values) & ((values > 0) if log else True)
        shown = np.log10(values[finite]) if log else values[finite]
        text = label
        if shown.size:
            low, high = float(shown.min()), float(shown.max())
            if high - low < 1e-12:
                low, high = low - 0.5, high + 0.5
            xs = left + 2 + (t[finite] - t_low) / t_span * (right - left - 5)
            ys = bottom - 2 - (shown - low) / (high - low) * (panel_height - 5)
            _line(frame, xs, ys, colour)
            scale = (lambda v: 10.0 ** v) if log else (lambda v: v)
            text = f"{label} {_number(float(values[finite][-1]))}  [{_number(scale(low))}, {_number(scale(high))}]"
        _text(frame, left, top - 13, text, colour=colour)
    _text(frame, left, height - 16, f"t {_number(t_low)} s")
    end = f"t {_number(t_high)} s"
    _text(frame, right - 8 * len(end), height - 16, end)
    return frame
