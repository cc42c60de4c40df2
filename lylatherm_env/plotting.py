"""Figures: the environment's ``rgb_array`` frame and run plots."""

from __future__ import annotations

import numpy as np


def render_history(history: list[tuple[float, float, float, float]]) -> np.ndarray:
    """An RGB frame of recent ``(t, rms|e|, kT, mean T)`` per control interval."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6, 4.5), dpi=80)
    canvas = FigureCanvasAgg(figure)
    axes = figure.subplots(3, 1, sharex=True)
    data = np.array(history, dtype=float).reshape(-1, 4)
    t = data[:, 0]
    for ax, column, label, log in zip(axes, (1, 2, 3), ("rms |e|", "kT", "mean T"), (True, False, True)):
        values = data[:, column]
        ax.plot(t, values, lw=1.2)
        ax.set_ylabel(label)
        if log and values.size and np.all(values > 0):
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    figure.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
