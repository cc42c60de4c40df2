"""The vector env's snapshots: ``get_state`` and ``set_state`` (mixed into ``LyLAThermVectorEnv``).

A state holds every sub-environment's :func:`~lylatherm_env.envs.snapshots.pack` dict and the
batch's own counters; a batch whose slots hold their own configurations
(:mod:`lylatherm_env.envs.instances`) also holds each slot's configuration fields
(``state["configs"]``), and ``set_state`` moves every slot back to its configuration.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env.envs import snapshots
from lylatherm_env.envs.lylatherm import INTERRUPTED
from lylatherm_env.limits import memory_limit


class VectorSnapshots:
    """``get_state`` / ``set_state`` of a vector env (its fields are ``LyLAThermVectorEnv``'s)."""

    _batch: Any
    _slots: Any

    def get_state(self: Any) -> dict[str, Any]:
        """Every sub-environment's state and the batch's own; :meth:`set_state` continues from it."""
        self._check_open()
        if self._interrupted:
            raise _core.RunFinishedError(INTERRUPTED)
        state = {
            "version": snapshots.STATE_VERSION,
            "sub_envs": [self.state_of(i) for i in range(self.num_envs)],
            "started": self._started.tolist(),
            "autoreset": self._autoreset.tolist(),
            "episode_steps": self._episode_steps.tolist(),
            "observations": self._observations.copy(),
        }
        if not self._slots.uniform:
            state["configs"] = [dict(fields) for fields in self._slots.fields]
        return {**state, **self._instance_state()}  # an instance set's selectors

    def set_state(self: Any, state: dict[str, Any]) -> None:
        """Restores a :meth:`get_state` dict; everything is checked before anything changes."""
        self._check_open()
        n = self.num_envs
        state = dict(state) if isinstance(state, dict) else state
        restore_instances = self._instance_snapshot(state)  # an instance set's selectors, checked
        configs = state.get("configs", [{}] * n) if isinstance(state, dict) else None
        moves = self._slots.requested(configs, range(n), n) if configs is not None else {}
        tasks = [moves[i][0] if i in moves else self.task for i in range(n)]
        parts, observations, episode_steps = snapshots.unpack_batch(
            state, n, [t.config for t in tasks], self._observations.shape)
        batch = _core.SimulationBatch(self.task.config, n, self.threads, memory_limit())
        for i, (run, *_rest) in enumerate(parts):
            if run is not None:
                batch.set(i, run)
        self._batch = batch
        self._interrupted = False
        for i in range(n):
            self._slots.assign(i, *moves.get(i, (self.task, {})))
        for i, (run, generator, law, schedule, k_t, temperature, history) in enumerate(parts):
            self._rngs[i] = generator
            self._laws[i] = law
            self._schedules[i] = schedule
            self._times[i] = 0.0 if run is None else run.time
            self._k_t[i] = k_t
            self._temperature[i] = temperature
            self._histories[i].clear()
            self._histories[i].extend(history)
        self._started = np.array(state["started"], dtype=bool)
        self._autoreset = np.array(state["autoreset"], dtype=bool)
        self._episode_steps = episode_steps
        self._observations = observations.copy()
        restore_instances()

    def state_of(self: Any, i: int) -> dict[str, Any]:
        """Sub-environment ``i``'s state, as ``LyLAThermEnv.get_state`` gives it."""
        return snapshots.pack(self._batch.get(i), self._rngs[i], tuple(self._laws[i].tolist()),
                              self._schedules[i], self._k_t[i], self._temperature[i],
                              list(self._histories[i]))
