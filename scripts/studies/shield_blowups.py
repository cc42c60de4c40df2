"""Where the approximation blow-ups of the shielded policies come from (issue 28, item 5).

The constrained comparison (``scripts/studies/constrained.py``) saw PPO behind the shield blow the
approximation up (episode RMS of ``|f - Phi|`` above the certificate's approximation limit) in a
few held-out episodes of ``LyLATherm-Disturbed-v1``, which the best constant kT never does. This
script isolates them: it runs each trained policy on the held-out seeds with its actions
recorded, then replays exactly those kT trajectories, seed by seed, under one change at a time:

- ``as trained``: the replay itself (it must reproduce the blow-ups: the check that the
  trajectory, not the policy's reaction to it, is what matters);
- ``augmented-freeze``: the augmented-error anti-windup plus the frozen gradient while saturated;
- ``no weight noise``: the same kT as a gain only (``weight_noise=False``);
- ``no actuator limit``: ``u_max = inf`` (the saturation taken away);
- ``constant mean kT``: each episode's own mean applied kT, held constant;
- ``its first 0.2 s as its third interval``: the trajectory with its first two requests replaced
  by its third (the policy asks kT = 0 at the start of some episodes);
- ``kT = 0``: no temperature at all (the controller's gain alone).

    python scripts/studies/shield_blowups.py /work/runs/constrained/ppo-shield-s* --out results/shield_blowups
    python scripts/studies/shield_blowups.py --short   # a committed shielded run, 2 seeds (CI)

It writes ``shield_blowups.json``, ``shield_blowups.md`` and the figure ``shield_blowups.png`` (the
applied kT of each blown-up episode) atomically into ``--out``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env.learning.controllers import ConstantKT, Policy, Recorded, Replay
from lylatherm_env.learning.episodes import Episodes, run_episodes
from lylatherm_env.learning.training import load
from lylatherm_env.outputs import atomic_write, write_json_atomically

#: The replays: a name and the environment overrides on top of the recorded policy's.
VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("as trained", {}),
    ("augmented-freeze", {"anti_windup": "augmented-freeze"}),
    ("no weight noise", {"weight_noise": False}),
    ("no actuator limit", {"u_max": math.inf}),
)


def summary(episodes: Episodes) -> dict[str, Any]:
    """The blown-up and diverged seeds of a set of episodes, the mean return and weight norm."""
    blown = [s for s, b in zip(episodes.seeds, episodes.metrics["approximation_blown_up"]) if b == 1.0]
    returns = np.asarray(episodes.metrics["return"], float)
    finite = returns[np.isfinite(returns) & (np.asarray(episodes.metrics["approximation_blown_up"]) == 0.0)]
    return {
        "blown_up_seeds": blown,
        "diverged_seeds": [s for s, d in zip(episodes.seeds, episodes.diverged) if d],
        "median_return": float(np.median(returns)),
        "mean_return_without_blow_ups": float(finite.mean()) if finite.size else math.nan,
        "max_theta_norm": [float(v) for v in episodes.metrics["max_theta_norm"]],
        "rms_f": [float(v) for v in episodes.metrics["rms_f"]],
        "mean_k_t": [float(v) for v in episodes.metrics["mean_k_t"]],
    }


def study(run: Path, seeds: list[int]) -> dict[str, Any]:
    """One trained run: its own episodes, its replays and the constant-mean-kT episodes."""
    model, normalize, meta = load(run)
    env_kwargs = meta["env_kwargs"]
    recorded = Recorded(Policy("policy", model, normalize))
    own = run_episodes(recorded, env_kwargs, seeds)
    rows: dict[str, Any] = {"policy": summary(own)}
    # The applied kT and the interval RMS of |e| of every episode that blew up, for the figure.
    traces = {str(seed): {"time": own.trace_t, "k_t": own.trace_k_t[i], "rms_e": own.trace_e[i]}
              for i, seed in enumerate(seeds) if seed in rows["policy"]["blown_up_seeds"]}
    for name, overrides in VARIANTS:
        rows[name] = summary(run_episodes(Replay(name, recorded, overrides), env_kwargs, seeds))
    start = Recorded(recorded.inner)
    start.actions = [recorded.actions[min(2, len(recorded.actions) - 1)]] * 2 + recorded.actions[2:]
    rows["its first 0.2 s as its third interval"] = summary(run_episodes(Replay("start", start, {}), env_kwargs, seeds))
    rows["kT = 0"] = summary(run_episodes(ConstantKT("zero", 0.0), env_kwargs, seeds))
    means = rows["policy"]["mean_k_t"]
    constant = [summary(run_episodes(ConstantKT("constant", k), env_kwargs, [seed]))
                for seed, k in zip(seeds, means)]
    rows["constant mean kT"] = {
        "blown_up_seeds": [s for s, c in zip(seeds, constant) if c["blown_up_seeds"]],
        "diverged_seeds": [s for s, c in zip(seeds, constant) if c["diverged_seeds"]],
        "max_theta_norm": [c["max_theta_norm"][0] for c in constant],
    }
    return {"run": str(run), "task": meta["task"], "rows": rows, "traces": traces}


def table(results: list[dict[str, Any]], seeds: list[int]) -> str:
    """The markdown summary: blown-up episodes per variant, summed over the runs."""
    names = ["policy", *(name for name, _ in VARIANTS), "constant mean kT", "its first 0.2 s as its third interval",
             "kT = 0"]
    lines = [f"Blown-up episodes (approximation RMS above the certificate's limit) of {len(results)} "
             f"shielded PPO runs on {len(seeds)} held-out seeds each, and the same kT trajectories "
             "replayed under one change at a time.", "",
             "| variant | blown up | diverged | seeds |", "|---|---|---|---|"]
    for name in names:
        blown = [(Path(r["run"]).name, s) for r in results for s in r["rows"][name]["blown_up_seeds"]]
        diverged = sum(len(r["rows"][name]["diverged_seeds"]) for r in results)
        total = len(results) * len(seeds)
        lines.append(f"| {name} | {len(blown)}/{total} | {diverged}/{total} | "
                     f"{', '.join(f'{run}:{seed}' for run, seed in blown) or '-'} |")
    return "\n".join(lines) + "\n"


def figure(results: list[dict[str, Any]], path: Path) -> None:
    """The applied kT of every blown-up episode against time, beside its own mean."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    episodes = [(Path(r["run"]).name, seed, trace) for r in results for seed, trace in r["traces"].items()]
    if not episodes:
        return
    fig, axes = plt.subplots(len(episodes), 1, figsize=(7.5, 2.6 * len(episodes)), squeeze=False)
    for ax, (run, seed, trace) in zip(axes[:, 0], episodes):
        end, k_t = np.asarray(trace["time"]), np.asarray(trace["k_t"], float)  # each interval's end and kT
        start = np.concatenate([[0.0], end[:-1]])
        ax.step(np.append(start, end[-1]), np.append(k_t, k_t[-1]), where="post",
                label="applied kT (policy behind the shield)")
        ax.axhline(np.nanmean(k_t), color="tab:orange", linestyle="--", label="its mean (held constant: no blow-up)")
        zero = np.flatnonzero(np.cumprod(k_t == 0.0))  # the leading intervals at kT = 0
        if zero.size:
            ax.axvspan(0.0, end[zero[-1]], color="tab:red", alpha=0.2,
                       label="kT = 0 at the start (replaced: no blow-up)")
        ax.set(xlabel="t (s)", ylabel="kT", title=f"{run}, held-out seed {seed}: the approximation blows up")
        ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda temporary: fig.savefig(temporary, dpi=120, format="png"))
    plt.close(fig)


#: ``--short``: a committed run behind the shield (``shield="clip"``, the task's default) with
#: saturation and the augmented anti-windup, and its held-out seeds.
SHORT_RUN = Path(__file__).resolve().parents[2] / "runs" / "verdict" / "ppo-LyLATherm-Disturbed-v2" / "seed-0"
SHORT_HELD_OUT = 2


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, run the study, write the results."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="*", type=Path, help="run folders of shielded policies (lylatherm train)")
    parser.add_argument("--short", action="store_true",
                        help=f"the CI mode: {SHORT_HELD_OUT} held-out seeds of runs/verdict's Disturbed-v2 seed 0 "
                             "unless runs are given")
    parser.add_argument("--first-seed", type=int, default=10_000, help="first held-out seed (default 10000)")
    parser.add_argument("--held-out", type=int, default=32, help="held-out seeds per run (default 32)")
    parser.add_argument("--out", type=Path, default=Path("results/shield_blowups"), help="output folder")
    args = parser.parse_args(argv)
    if args.short:
        args.held_out = SHORT_HELD_OUT
        args.runs = args.runs or [SHORT_RUN]
    if not args.runs:
        parser.error("give at least one run folder (or --short)")
    seeds = list(range(args.first_seed, args.first_seed + args.held_out))
    results = []
    for run in args.runs:
        print(f"{run}: {len(seeds)} held-out episodes and {len(VARIANTS) + 1} replays", flush=True)
        results.append(study(run, seeds))
    args.out.mkdir(parents=True, exist_ok=True)
    report = {"seeds": seeds, "variants": dict(VARIANTS), "results": results,
              "command": "python " + " ".join([sys.argv[0], *(argv if argv is not None else sys.argv[1:])])}
    write_json_atomically(args.out / "shield_blowups.json", report)
    text = table(results, seeds)
    atomic_write(args.out / "shield_blowups.md", lambda path: path.write_text(text))
    figure(results, args.out / "shield_blowups.png")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
