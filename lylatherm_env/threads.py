"""The learner's and the environment's threads, chosen together.

A training loop of stable-baselines3 or RLlib takes turns: the batch steps its sub-environments
(on the engine's worker threads, the GIL released), then the learner updates a small MLP (on
torch's intra-op threads). Left alone, torch starts one OpenMP thread per core, and its threads
spin for a while after each operation, on the cores the engine's workers are about to use. On 2
cores that cost a third of a lone run's speed and two thirds of two runs' side by side
(``docs/engine.md``, "Threads for training").

:func:`plan_threads` picks the counts (by default one torch thread, since a 64x64 policy has
nothing to share out, and every core for the batch, which steps while the learner waits);
:func:`apply_threads` puts the learner's count into effect. ``lylatherm train``, the examples and
the RLlib path use them. The engine's own pool sleeps when idle (rayon parks its workers after a
few rounds without work).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass

from lylatherm_env._validation import as_count
from lylatherm_env.limits import available_cores

#: torch's intra-op threads for a small MLP policy: one (its matrices are 64 wide).
DEFAULT_LEARNER_THREADS = 1


@dataclass(frozen=True)
class ThreadPlan:
    """How many threads the learner (torch's intra-op pool) and the batch's workers use."""

    learner: int
    env: int


def plan_threads(learner: int | None = None, env: int | None = None) -> ThreadPlan:
    """The thread counts of one training run.

    Args:
        learner: torch's intra-op threads (default :data:`DEFAULT_LEARNER_THREADS`).
        env: the batch's worker threads (default: every available core; the batch steps while
            the learner waits, so the two never compete).
    """
    learner = DEFAULT_LEARNER_THREADS if learner is None else as_count("learner_threads", learner, low=1)
    env = available_cores() if env is None else as_count("threads", env, low=1)
    return ThreadPlan(learner=learner, env=env)


def apply_threads(plan: ThreadPlan) -> None:
    """Sets torch's intra-op threads.

    Sets torch's intra-op threads to ``plan.learner``. Before torch is imported, it also
    asks OpenMP to let idle threads sleep (``OMP_WAIT_POLICY=PASSIVE``, unless already set), so
    that torch's pool does not spin on the engine's cores between updates.
    """
    if "torch" not in sys.modules:
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import torch

    if torch.get_num_threads() != plan.learner:
        torch.set_num_threads(plan.learner)


__all__ = ["DEFAULT_LEARNER_THREADS", "ThreadPlan", "apply_threads", "plan_threads"]
