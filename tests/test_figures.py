"""The learning tools' figures are readable: the axes that their data would otherwise defeat."""

import numpy as np

from lylatherm_env.learning import evaluation, overview
from lylatherm_env.learning.episodes import Episodes


def test_tasks_figure_keeps_the_sweeps_small_kt_apart():
    # A sweep like lylatherm tasks': 0, then geometric up to the top of the range.
    k_ts = [0.0, 0.0022, 0.0059, 0.0159, 0.114, 0.823, 2.209]
    sweep = [{"k_t": k, "mean_return": -r} for k, r in zip(k_ts, [40, 31, 30, 8, 5, 4, 6])]
    report = {"tasks": {"T": {"sweep": sweep, "schedules": [{"mean_return": -3.5}]}}}
    ax = overview.draw_figure(report).axes[0]
    pixels = ax.transData.transform([(k, 10.0) for k in k_ts])[:, 0]
    # On a linear axis the first four points would lie within 3 pixels of each other.
    assert np.min(np.diff(pixels)) > 20, pixels
    assert ax.get_xlim()[0] == 0.0 and ax.get_xlim()[1] > max(k_ts)


def test_evaluation_figure_labels_a_cost_axis_narrower_than_a_decade():
    def controller(name, costs):
        return Episodes(name=name, seeds=[0, 1], metrics={"return": [-c for c in costs]},
                        trace_t=[0.1, 0.2], trace_e=[[0.01, 0.02], [0.02, 0.01]],
                        trace_k_t=[[1.0, 1.5], [1.0, 1.5]])

    results = [controller("policy", [20.5, 21.0]), controller("constant", [22.0, 24.0]),
               controller("schedule", [21.5, 38.0])]
    report = {"task": "T", "algo": "ppo", "timesteps": 1, "held_out_seeds": [0, 1]}
    figure = evaluation.draw_figure(report, results)
    figure.draw_without_rendering()
    returns_ax = figure.axes[-1]
    low, high = returns_ax.get_xlim()
    ticks = returns_ax.xaxis.get_majorticklocs().tolist() + returns_ax.xaxis.get_minorticklocs().tolist()
    labels = returns_ax.get_xticklabels(which="both")
    shown = [t.get_text() for t, x in zip(labels, ticks) if low <= x <= high and t.get_text()]
    assert len(shown) >= 2, shown
