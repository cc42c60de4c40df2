"""``python -m lylatherm_env``: the ``lylatherm`` command (see :mod:`lylatherm_env.cli`)."""

import sys

from lylatherm_env.cli import main

if __name__ == "__main__":
    sys.exit(main())
