"""Writes ``lylatherm_env/learning/reference_baselines.json``: the shipped baselines that ``lylatherm score``
normalises against, read off the open-loop study (``docs/data/open_loop_baselines``, issue 50).

    python3 scripts/tools/generate_reference_baselines.py [--check] [--verify SEEDS]

For every task of the study: its environment's arguments, the tuning and held-out seeds, and
each of the four tuned baselines (the best constant kT, the two-level step, the CMA-ES schedule,
the refined decay) as the exact controller the study chose (rebuilt from the study's candidate
lists and budgets, each rebuilt candidate's name checked against the study's), with its
held-out returns per seed; the strongest baseline (the best tuning mean, chosen on the tuning
seeds only); and the committed learned runs' held-out returns per seed. ``--check`` fails when
the file differs from what the study gives; ``--verify K`` also replays every baseline on the
first ``K`` held-out seeds and compares the returns with the study's, bit for bit.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "docs" / "data" / "open_loop_baselines" / "open_loop_baselines.json"
OUT = ROOT / "lylatherm_env" / "learning" / "reference_baselines.json"
BASELINES = ("constant", "two_level", "cma", "decay")

def runs(values: tuple[float, ...]) -> list[list[float]]:
    """A per-interval schedule as ``[[kT, intervals], ...]``."""
    out: list[list[float]] = []
    for v in values:
        if out and out[-1][0] == v:
            out[-1][1] += 1
        else:
            out.append([v, 1])
    return out


def rebuilt(task_entry: dict[str, Any], key: str) -> Any:
    """The controller the study chose for baseline ``key``, rebuilt from its candidates."""
    from lylatherm_env.learning.baselines import constants
    from lylatherm_env.learning.controllers import DecaySchedule
    from lylatherm_env.learning.open_loop_schedules import piecewise_constant, task_of, two_level_step
    from lylatherm_env.tasks.actions import DECAY_TIMES

    tuning = task_entry["tunings"][key]
    task = task_of(task_entry["env_kwargs"])
    names = [c["name"] for c in tuning["candidates"]]
    scores = [c["mean_return"] for c in tuning["candidates"]]
    best = int(np.argmax(scores))
    if key == "constant":
        candidates = constants(task, task_entry["settings"]["points"])
    elif key == "two_level":
        budget = tuning["budget"]
        grid = [two_level_step(task, k, v) for k in budget["k"] for v in budget["k_t"]]
        best_k = budget["k"][int(np.argmax(scores[:len(grid)])) // len(budget["k_t"])]
        candidates = grid + [two_level_step(task, best_k, v) for v in budget["refined_k_t"]]
    elif key == "cma":
        budget = tuning["budget"]
        chosen = piecewise_constant(task, budget["best_k_t"], budget["starts"])
        return chosen, None
    else:
        top = task.k_t_max
        coarse = [DecaySchedule(f"decay kT0 = {k0:.3g}, tau = {tau:g} s, floor = {fl:.3g}", k_t0=k0, tau=tau, floor=fl)
                  for k0 in (top, top / 2) for tau in (0.3, 1.0, 3.0) for fl in (0.05 * top, 0.15 * top, 0.3 * top)]
        centre = coarse[int(np.argmax(scores[:len(coarse)]))]
        fine = []
        for a in task_entry["settings"]["decay"]["taus"]:
            for b in task_entry["settings"]["decay"]["floors"]:
                if a == 1.0 and b == 1.0:
                    continue
                tau = float(np.clip(centre.tau * a, *DECAY_TIMES))
                fl = float(np.clip(centre.floor * b, 0.0, top))
                fine.append(DecaySchedule(f"decay kT0 = {centre.k_t0:.3g}, tau = {tau:.3g} s, floor = {fl:.3g}",
                                          k_t0=centre.k_t0, tau=tau, floor=fl))
        candidates = coarse + fine
    if [c.name for c in candidates] != names:
        raise SystemExit(f"{task_entry['env_kwargs']}: the rebuilt {key} candidates are not the study's")
    return candidates[best], best


def description(controller: Any) -> dict[str, Any]:
    """A controller as data (:func:`lylatherm_env.learning.reference_scores.controller_of` reads it)."""
    from lylatherm_env.learning.controllers import ConstantKT, DecaySchedule

    if isinstance(controller, ConstantKT):
        return {"kind": "constant", "k_t": controller.k_t, "law": controller.law}
    if isinstance(controller, DecaySchedule):
        return {"kind": "decay", "k_t0": controller.k_t0, "tau": controller.tau, "floor": controller.floor}
    return {"kind": "open_loop", "runs": runs(controller.k_t)}


def reference(study: dict[str, Any]) -> dict[str, Any]:
    """The file's data from the study."""
    out = {}
    for task_id, entry in study["tasks"].items():
        strongest = max(BASELINES, key=lambda k: entry["tunings"][k]["best_score"])
        baselines = {}
        for key in BASELINES:
            controller, _ = rebuilt(entry, key)
            baselines[key] = {"name": entry["tunings"][key]["best"], "controller": description(controller),
                              "tuning_mean": entry["tunings"][key]["best_score"],
                              "returns": entry["held_out"][key]["returns"]}
        rows = {}
        for test in entry["feedback"]:
            row = rows.setdefault(test["row"], {"runs": [], "returns": []})
            row["runs"].append(Path(test["run"]).relative_to(Path(test["run"]).parents[1]).as_posix())
            row["returns"].append(test["policy_returns"])
        out[task_id] = {"env_kwargs": entry["env_kwargs"], "tuning_seeds": entry["tuning_seeds"],
                        "held_out_seeds": entry["held_out_seeds"], "strongest": strongest,
                        "baselines": baselines, "rows": rows,
                        # what lylatherm_env.learning.strongest reads to reuse the tunings (an installed
                        # package has no docs/ folder)
                        "settings": entry["settings"], "tunings": entry["tunings"]}
    return out


def text(data: dict[str, Any]) -> str:
    """The file's text (JSON)."""
    return json.dumps({"generated_by": "scripts/tools/generate_reference_baselines.py",
                       "source": "docs/data/open_loop_baselines/open_loop_baselines.json", "tasks": data},
                      indent=1) + "\n"


def verify(data: dict[str, Any], count: int) -> None:
    """Every baseline replayed on the first ``count`` held-out seeds, against the study's returns."""
    from lylatherm_env.learning.episodes import run_episodes
    from lylatherm_env.learning.reference_scores import controller_of

    for task_id, entry in data.items():
        seeds = entry["held_out_seeds"][:count]
        for key, baseline in entry["baselines"].items():
            got = run_episodes(controller_of(baseline, entry), entry["env_kwargs"], seeds).metrics["return"]
            want = baseline["returns"][:count]
            print(f"{task_id} {key}: {'same' if got == want else 'DIFFERENT'} {got} {want}", flush=True)
            if got != want:
                raise SystemExit(1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail when the file is not what the study gives")
    parser.add_argument("--verify", type=int, default=0, metavar="K", help="replay the first K held-out seeds")
    args = parser.parse_args()  # the installed package (or PYTHONPATH's) replays the baselines
    data = reference(json.loads(STUDY.read_text()))
    source = text(data)
    if args.check:
        if not OUT.exists() or OUT.read_text() != source:
            raise SystemExit(f"{OUT.relative_to(ROOT)} is not what the study gives: run {Path(__file__).name}")
        print(f"{OUT.relative_to(ROOT)} is up to date")
    else:
        OUT.write_text(source)
        print(f"wrote {OUT.relative_to(ROOT)}")
    if args.verify:
        verify(data, args.verify)


if __name__ == "__main__":
    main()
