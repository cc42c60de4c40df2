"""Learning the temperature with stable-baselines3: ``lylatherm train``, ``evaluate`` and ``verdict``.

- :mod:`.training`: PPO or SAC on the native batch (through ``lylatherm_env.sb3``), with
  observation and reward normalisation, checkpoints, a monitor CSV and optional TensorBoard.
- :mod:`.controllers`: what chooses the action in an evaluation (a saved policy, a constant kT,
  a paper law).
- :mod:`.evaluation`: a policy against fixed baselines on held-out seeds, with intervals.
- :mod:`.verdict`: runs across training seeds, aggregated with rliable (``lylatherm verdict``),
  with :mod:`.curves`, their learning curves and whether they have flattened.
- :mod:`.policy`: a trained policy as something to use: :func:`load_policy`, ``act``,
  ``rollout``.
- :mod:`.threads`: the learner's and the environment's thread counts, chosen together.
- :mod:`.command`: the command line.
"""

from lylatherm_env.learning.policy import Rollout, TrainedPolicy, load_policy

__all__ = ["Rollout", "TrainedPolicy", "load_policy"]
