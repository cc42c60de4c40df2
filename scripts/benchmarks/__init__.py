"""The benchmark scripts, and ``interleaved``, the A/B rounds they share.

A script here is run by its path (``python3 scripts/benchmarks/bench_ab.py``); it puts
``scripts/`` on ``sys.path`` and imports ``benchmarks.interleaved`` as a module of this package,
as the tests do.
"""
