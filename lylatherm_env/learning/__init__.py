"""Learning the temperature with stable-baselines3: ``lylatherm train``, ``evaluate`` and ``verdict``.

Each module does one job:

- :mod:`.run_folder`: the run folder's format (``training.json``, checkpoints, statistics,
  replay buffers, ``monitor.csv``) and :func:`~.run_folder.load`.
- :mod:`.training`: one training run, PPO, SAC or PPO-Lagrangian on the native batch (through
  ``lylatherm_env.integrations.sb3``), from a :class:`~lylatherm_env.settings.TrainSettings`.
- :mod:`.seeds`: several training seeds, one run folder each, here or on Ray.
- :mod:`.lagrangian`: PPO-Lagrangian, the constrained formulation's learner.
- :mod:`.options`: a run's settings as ``lylatherm train`` words and back.
- :mod:`.controllers`: what chooses the action in an evaluation (a saved policy, a constant kT,
  a paper law).
- :mod:`.episodes`: a controller's episodes on held-out or tuning seeds, in one batch.
- :mod:`.baselines`: the baselines, tuned on tuning seeds.
- :mod:`.open_loop`: the open-loop baselines (the two-level step, the CMA-ES schedule, the refined
  decay), tuned on tuning seeds, and :mod:`.open_loop_schedules`, the schedules they tune and
  their scores in one batch.
- :mod:`.strongest`: the open-loop baselines in ``evaluate``, ``tasks`` and ``verdict`` (the
  committed tunings, checked, or tuned here and cached; on instances too) and the strongest
  baseline, :mod:`.open_loop_records`, a recorded tuning rebuilt and checked, and
  :mod:`.baseline_table`, every baseline of a task with its tuning mean, search budget and command.
- :mod:`.feedback`: the feedback test, a policy against its own mean ``kT(t)`` played back
  open-loop.
- :mod:`.evaluation`: a policy against the baselines on held-out seeds, with intervals, and
  :mod:`.evaluation_report`, its report writer.
- :mod:`.verdict`: runs across training seeds, aggregated with rliable, :mod:`.verdict_runs`,
  the runs grouped and their held-out episodes cached, and :mod:`.verdict_report`, its report
  writer.
- :mod:`.curves`: the runs' learning curves and whether they have flattened.
- :mod:`.bootstrap`: rliable's bootstrap intervals, drawn from a given generator.
- :mod:`.overview`: per task, the constant-kT sweep and the tuned baselines (``lylatherm tasks``).
- :mod:`.score`: any policy (a batched callable) against the shipped baselines, across
  instances (``lylatherm score``); :mod:`.reference_scores`, the shipped baselines and the
  reference-score table; :mod:`.instance_options`, the ``--instances`` option;
  :mod:`.instance_scoring`, ``evaluate``, ``tasks`` and ``verdict`` across instances (the
  baselines tuned on the train instances, a table per instance).
- :mod:`.policy`: a trained policy as something to use: :func:`load_policy`, ``act``,
  ``rollout``.
- :mod:`.command`, :mod:`.rllib`, :mod:`.threads`: earlier homes, deprecated (the command line is
  :mod:`lylatherm_env.commands`, RLlib :mod:`lylatherm_env.integrations.rllib`, the threads
  :mod:`lylatherm_env.threads`).
"""

from lylatherm_env.learning.policy import Rollout, TrainedPolicy, load_policy

__all__ = ["Rollout", "TrainedPolicy", "load_policy"]
