"""Score a hand-written temperature schedule against the tuned baselines: no ``lylatherm train`` needed.

    python examples/score_a_schedule.py                      # LyLATherm-Changing-v0, 16 held-out seeds
    python examples/score_a_schedule.py --instances test     # on its test instances (baselines tuned on train)
    python examples/score_a_schedule.py --short              # 2 seeds (what CI runs)
    lylatherm score --policy examples/score_a_schedule.py:policy --task LyLATherm-Changing-v0

``policy`` is what ``lylatherm score`` and ``lylatherm_env.learning.score.score`` take: a batched
callable from observations ``(N, d)`` to actions ``(N, 1)`` in ``[-1, 1]``. This one reads two
entries of the observation (``docs/tasks/LyLATherm-v0.md`` has the layout): the time ``t / t_f``
(the last entry; the context of ``obs_context`` would follow it) and the tracking error ``e``
(the first ``n``). It runs the top of the ``kT`` range through the first interval (the transient
from ``x(0)``), then lowers ``kT`` while the error is small: a feedback rule in the spirit of the
tuned two-level step.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lylatherm_env.learning.score import markdown, score

#: The plant's dimension (the paper's plant: the error is the first 5 entries).
DIMENSION = 5

#: The time entry, ``t / t_f``, of the paper plant's observation (``3 n + 3``).
TIME = 3 * DIMENSION + 3


def policy(observations: np.ndarray) -> np.ndarray:
    """Action +1 (``kT = k_t_max``) in the first interval, then -0.55 (``kT = 0.225 k_t_max``), a
    little more where ``|e|`` is above 0.05."""
    first = observations[:, TIME] < 0.005  # t < 0.05 s of the 10 s episode: the first interval
    error = np.linalg.norm(observations[:, :DIMENSION], axis=1)
    action = np.where(error > 0.05, -0.45, -0.55)
    return np.where(first, 1.0, action).astype(np.float32)[:, None]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="2 seeds, for CI")
    parser.add_argument("--task", default="LyLATherm-Changing-v0", help="a task with shipped baselines")
    parser.add_argument("--instances", default=None, help="train, test or a CSV file (default: the task's own)")
    parser.add_argument("--out", type=Path, default=Path("schedule_score.json"), help="the report")
    args = parser.parse_args()
    seeds = [10_000, 10_001] if args.short else None
    report = score(policy, args.task, instances=args.instances, seeds=seeds, name="hand-written schedule")
    args.out.write_text(json.dumps(report, indent=1))
    print(markdown(report))


if __name__ == "__main__":
    main()
