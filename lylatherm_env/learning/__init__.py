"""Learning the temperature with stable-baselines3: ``lylatherm train`` and ``lylatherm evaluate``.

- :mod:`.training`: PPO or SAC on the native batch (through ``lylatherm_env.sb3``), with
  observation and reward normalisation, checkpoints, a monitor CSV and optional TensorBoard.
- :mod:`.controllers`: what chooses the action in an evaluation (a saved policy, a constant kT,
  a paper law).
- :mod:`.evaluation`: a policy against fixed baselines on held-out seeds, with intervals.
- :mod:`.command`: the command line.
"""
