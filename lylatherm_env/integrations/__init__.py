"""The framework adapters: the environments as other libraries' learners expect them.

- :mod:`.sb3`: the native batch as a stable-baselines3 ``VecEnv`` (``LyLAThermVecEnv``).
- :mod:`.safety`: Safety-Gymnasium's step signature, the cost in the tuple.
- :mod:`.rllib`: Ray RLlib's env creator, and PPO on N env runners.
- :mod:`.dacbench`: a task as a DACBench benchmark, with its train and test instance sets.

Each needs its library, imported only with its module (``lylatherm_env.sb3``,
``lylatherm_env.safety`` and ``lylatherm_env.learning.rllib``, their earlier homes, still work,
with a ``DeprecationWarning``).
"""
