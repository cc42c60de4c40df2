"""``lylatherm reproduce``: runs the plan, prints the tables, writes the report and figures.

    lylatherm reproduce [--seeds N] [--quick] [--out DIR] [--backend local|ray] [--noise-stream lanes]

The report directory holds ``report.md`` (the printed tables), ``report.json`` (every number,
with intervals; strict JSON, null where a value is undefined), ``runs.csv`` (one line per run)
and the PNG figures. It is written beside its destination and renamed into place at the end, so
an interrupted or failed run leaves the previous report intact. The exit status is 0 when
the published-code rows match Table 1 (S1 always; S2..S4 when torch is importable), else 1.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from lylatherm_env._core import NOISE_STREAMS, resolve_config
from lylatherm_env._validation import as_count
from lylatherm_env.outputs import atomic_directory, check_destination
from lylatherm_env.published import published_increments, published_initial_weights, torch_available
from lylatherm_env.reproduce import figures, plan, report
from lylatherm_env.reproduce.backends import run_all
from lylatherm_env.rollout import simulate_many
from lylatherm_env.settings import DEFAULT_BACKEND

#: Seeds of the default run and of ``--quick``.
DEFAULT_SEEDS, QUICK_SEEDS = 16, 4

#: The report directory.
DEFAULT_OUT = "lylatherm-report"

#: Recording stride of the trajectory figure (inner steps).
FIGURE_STRIDE = 100


def reproduce(seeds: int = DEFAULT_SEEDS, out: Path | str = DEFAULT_OUT, backend: str = DEFAULT_BACKEND,
              ray_address: str | None = None, use_torch: bool | None = None, make_figures: bool = True,
              progress: bool = True, quick: bool = False, ablations: bool = True,
              noise_stream: str = NOISE_STREAMS[0]) -> dict[str, Any]:
    """Runs the whole reproduction and writes the report.

    Returns the report dict. ``noise_stream`` applies to every run that draws its Wiener
    increments (not to those given the published ones).

    Args:
        seeds: Noise and initial-weight seeds of the study.
        out: The report directory.
        backend: ``"local"`` threads or ``"ray"`` tasks.
        ray_address: With ``"ray"``, the cluster to join (None: a local Ray).
        use_torch: Use the published increments (None: when torch is importable).
        make_figures: Write the PNG figures.
        progress: Show progress bars.
        quick: The quick study (fewer seeds).
        ablations: Run the ablations.
        noise_stream: The Wiener increments' generator of every seeded run.

    Returns:
        The report, as written to ``report.json``.
    """
    as_count("seeds (--seeds)", seeds, low=1)
    resolve_config("paper", {"noise_stream": noise_stream})  # a bad name fails here, before any run
    out = Path(out)
    check_destination(out)
    start = time.perf_counter()
    torch = torch_available() if use_torch is None else (use_torch and torch_available())
    weights = published_initial_weights()
    increments = published_increments() if torch else None
    runs = (plan.published_runs(weights, increments, seeds) + plan.road_runs(weights, seeds)
            + plan.paper_runs(seeds) + (plan.ablation_runs(seeds) if ablations else []))
    stream = {} if noise_stream == "sequential" else {"noise_stream": noise_stream}
    results = run_all([{**r.kwargs, **stream} for r in runs], backend=backend, desc="reproduce",
                      progress=progress, address=ray_address)
    meta: dict[str, Any] = {"seeds": seeds, "backend": backend, "torch": torch, "quick": quick,
                            "runs": len(runs), "noise_stream": noise_stream}
    with atomic_directory(out) as work:
        figure_paths: list[str] = []
        if make_figures:
            recorded = simulate_many([{"preset": "paper", "case": c, "seed": 0,
                                       "record_stride": FIGURE_STRIDE, **stream} for c in plan.CASE_NAMES])
            figures.trajectories(dict(zip(plan.CASE_NAMES, recorded)), work / "trajectories.png",
                                 "Paper preset, seed 0: S1..S4")
            figure_paths.append(str(out / "trajectories.png"))
        meta["elapsed_s"] = time.perf_counter() - start
        built = report.build(runs, results, meta)
        if make_figures:
            per_seed = built["paper"]["per_seed"]
            values = {m: {c: per_seed[c][m] for c in plan.CASE_NAMES} for m in report.METRICS}
            figures.distributions(values, work / "distributions.png", f"Paper preset across {seeds} seeds")
            figure_paths.append(str(out / "distributions.png"))
            if "ablations" in built:
                figures.ablations(built["ablations"], work / "ablations.png",
                                  f"What the improvement is made of ({seeds} seeds, mean and 95% interval)")
                figure_paths.append(str(out / "ablations.png"))
        meta["figures"] = figure_paths
        meta["elapsed_s"] = time.perf_counter() - start
        report.write(built, runs, results, work)
    return built
