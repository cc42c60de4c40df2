"""Ray RLlib PPO on the native batch, on N env runners: local by default, or a Ray cluster.

    pip install "lylatherm_env[rllib]"
    python examples/rllib_ppo.py --env-runners 2                    # a local Ray instance
    python examples/rllib_ppo.py --env-runners 16 --ray-address auto   # join a running cluster
    python examples/rllib_ppo.py --short                            # 1 iteration, 2 runners (CI)

Each env runner steps ``--envs-per-runner`` sub-environments as one Rust batch
(``gym_env_vectorize_mode="vector_entry_point"``). The plain task ID works in every runner
because ``lylatherm_env.integrations.rllib.register_with_rllib`` puts its creator in Ray's registry;
``"lylatherm_env:LyLATherm-v0"`` works as well without it. Progress is one line per iteration;
Ctrl-C stops after saving what was done. The run's settings, every iteration and the env
steps per second go to ``OUT/summary.json``, the algorithm's checkpoint to ``OUT/checkpoint``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import ray

from lylatherm_env.integrations.rllib import (
    RLlibRun,
    ppo_config,
    report_line,
    throughput,
    train_iterations,
    write_summary,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="1 iteration of 512 steps on 2 runners (for CI)")
    parser.add_argument("--task", default="LyLATherm-v0", help="a registered task ID (plain)")
    parser.add_argument("--env-runners", type=int, default=2, help="RLlib env runners (0: sample in the driver)")
    parser.add_argument("--envs-per-runner", type=int, default=8, help="sub-environments per runner (one batch)")
    parser.add_argument("--iterations", type=int, default=20, help="training iterations")
    parser.add_argument("--train-batch-size", type=int, default=4000, help="env steps per iteration")
    parser.add_argument("--ray-address", default=None,
                        help="a Ray cluster to join (e.g. 'auto' or 'ray://host:10001'); default: start one here")
    parser.add_argument("--seed", type=int, default=0, help="RLlib's seed (env runners seed their envs from it)")
    parser.add_argument("--out", type=Path, default=Path("rllib_ppo_run"), help="folder for the summary and checkpoint")
    args = parser.parse_args()
    if args.short:
        args.env_runners, args.envs_per_runner, args.iterations, args.train_batch_size = 2, 4, 1, 512

    run = RLlibRun(env_id=args.task, env_runners=args.env_runners, envs_per_runner=args.envs_per_runner,
                   train_batch_size=args.train_batch_size, minibatch_size=min(256, args.train_batch_size),
                   num_epochs=2 if args.short else 10, seed=args.seed)
    ray.init(address=args.ray_address, include_dashboard=False, log_to_driver=False)
    algo = ppo_config(run).build_algo()
    iterations = []
    try:
        for iteration in train_iterations(algo, args.iterations):
            iterations.append(iteration)
            print(report_line(iteration), flush=True)
    except KeyboardInterrupt:
        print(f"interrupted after {len(iterations)} iterations; saving them")
    finally:
        args.out.mkdir(parents=True, exist_ok=True)
        checkpoint = algo.save_to_path(str((args.out / "checkpoint").absolute()))
        write_summary(args.out / "summary.json", run, iterations, {"checkpoint": str(checkpoint)})
        algo.stop()
        ray.shutdown()
    print(f"{throughput(iterations):.0f} env steps/s (sampling and learning; "
          f"{throughput(iterations, sampling_only=True):.0f}/s while sampling); summary in {args.out / 'summary.json'}")


if __name__ == "__main__":
    main()
