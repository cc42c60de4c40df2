"""``lylatherm reproduce``: Table 1, the road to the paper, Monte Carlo.

The help text is :mod:`lylatherm_env.reproduce.command`'s documentation.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lylatherm_env._core import NOISE_STREAMS
from lylatherm_env._help import plain
from lylatherm_env.reproduce import command, report
from lylatherm_env.reproduce.command import DEFAULT_OUT, DEFAULT_SEEDS, QUICK_SEEDS
from lylatherm_env.settings import BACKENDS, DEFAULT_BACKEND

#: The subcommand's name and its line in ``lylatherm --help``.
NAME, HELP = "reproduce", "Table 1, the road to the paper, Monte Carlo"


def description() -> str:
    """The ``lylatherm reproduce --help`` text.

    Returns:
        The documentation of :mod:`lylatherm_env.reproduce.command`, without markup.
    """
    return plain(command.__doc__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``reproduce`` options."""
    parser.add_argument("--seeds", type=int, default=None,
                        help=f"noise / initial-weight seeds (default {DEFAULT_SEEDS}; --quick {QUICK_SEEDS})")
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_SEEDS} seeds: under a minute")
    parser.add_argument("--out", type=Path, default=Path(DEFAULT_OUT),
                        help=f"report directory (default ./{DEFAULT_OUT})")
    parser.add_argument("--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
                        help="local threads, or Ray tasks (pip install 'lylatherm_env[ray]')")
    parser.add_argument("--ray-address", default=None,
                        help="Ray cluster to join (default: start a local instance)")
    parser.add_argument("--no-torch", action="store_true",
                        help="do not use the published increments even if torch is importable")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--no-ablations", action="store_true",
                        help="skip the ablations (gain-matched, noise only, noise with compensation)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--noise-stream", choices=NOISE_STREAMS, default=NOISE_STREAMS[0],
                        help="the Wiener increments' generator of every seeded run (default sequential: "
                             "the recorded figures; lanes: the same study on the other stream)")


def main(args: argparse.Namespace) -> int:
    """Runs ``reproduce`` from parsed arguments, prints the tables; 0 when Table 1 matches."""
    seeds = args.seeds if args.seeds is not None else (QUICK_SEEDS if args.quick else DEFAULT_SEEDS)
    built = command.reproduce(seeds=seeds, out=args.out, backend=args.backend, ray_address=args.ray_address,
                      use_torch=not args.no_torch, make_figures=not args.no_figures,
                      progress=not args.no_progress, quick=args.quick, ablations=not args.no_ablations,
                      noise_stream=args.noise_stream)
    print(report.markdown(built))
    print(f"report written to {args.out}/ (report.md, report.json, runs.csv"
          + (", figures" if not args.no_figures else "") + ")")
    checked = [e["matches"] for e in built["published"].values() if e["matches"] is not None]
    return 0 if all(checked) else 1
