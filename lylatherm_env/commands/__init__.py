"""The ``lylatherm`` subcommands, one module each; none imports another.

- :mod:`.reproduce`: ``lylatherm reproduce``, Table 1, the road to the paper, Monte Carlo.
- :mod:`.train`: ``lylatherm train``, one run or one per training seed.
- :mod:`.evaluate`: ``lylatherm evaluate``, a trained policy against tuned baselines.
- :mod:`.verdict`: ``lylatherm verdict``, runs across training seeds, aggregated with rliable.
- :mod:`.tasks`: ``lylatherm tasks``, per task the constant-kT sweep and the tuned baselines.
- :mod:`.uub`: ``lylatherm uub``, UUB-p measured over a kT grid.
- :mod:`.score`: ``lylatherm score``, any policy against the tuned baselines, across instances.

Each module has ``NAME`` and ``HELP`` (its line in ``lylatherm --help``), ``description()``
(its ``--help`` text), ``add_arguments(parser)`` and ``main(args)``; :mod:`lylatherm_env.cli`
puts them in one table.
"""
