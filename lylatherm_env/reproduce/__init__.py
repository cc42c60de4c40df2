"""``lylatherm reproduce``: the paper's Table 1, the road to it and a Monte Carlo study.

``lylatherm reproduce``: the paper's Table 1, the road from the published code to the paper,
and a Monte Carlo study of the paper preset, written as a report with figures.

- :mod:`.plan`: which runs each section needs (the published-code rows, the road's rungs, the
  paper preset over seeds).
- :mod:`.backends`: where the runs execute (this machine's threads, or Ray tasks).
- :mod:`.statistics`: means, 95% intervals, paired improvements.
- :mod:`.report`: the tables (Markdown, CSV, JSON) built from the results.
- :mod:`.figures`: the PNG figures.
- :mod:`.command`: the command line.
"""

from lylatherm_env.reproduce.command import reproduce

__all__ = ["reproduce"]
