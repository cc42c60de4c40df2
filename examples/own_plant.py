"""Your own plant, from its equations to a trained temperature policy (docs/own_plant.md).

    python examples/own_plant.py             # 20k PPO steps, 16 held-out seeds, t_f = 10 s
    python examples/own_plant.py --short     # 256 steps, 4 seeds, t_f = 2 s (what CI runs)

A damped Duffing oscillator, which is not one of the project's plants, declared as expressions:
the engine compiles them once and steps them at compiled speed, without Python. Then one run,
its certificate, a short PPO training of the temperature policy on the native batch, and the
policy against the constant kT = 0 on held-out seeds, paired by seed (what ``lylatherm evaluate``
reports for a run folder).
"""

from __future__ import annotations

import argparse

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

import lylatherm_env as L
from lylatherm_env.integrations.sb3 import LyLAThermVecEnv
from lylatherm_env.learning.controllers import ConstantKT, Policy
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.evaluation import paired


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="a few hundred steps and 4 seeds (for CI)")
    args = parser.parse_args()
    steps, seeds, t_f = (256, 4, 2.0) if args.short else (20_000, 16, 10.0)

    # -- the user's code: <= 30 lines from here to the end of main (docs/own_plant.md) --
    duffing = L.Plant(
        "duffing", states=["x", "v"],
        drift={"x": "v", "v": "-delta * v - alpha * x - beta * x^3"},
        reference={"x": "A * sin(w * t)", "v": "A * w * cos(w * t)"},  # x_d'(t) is the engine's
        x0=[0.5, 0.0],
        parameters={"delta": (0.2, 0, 5), "alpha": (-1.0, -10, 10), "beta": (1.0, 0, 10),
                    "A": (1.0, 0, 3), "w": (1.2, 0.1, 10)},
    )
    task = {"plant": duffing, "t_f": t_f, "state_bound": 10.0}  # the parameters are fields too
    run = L.simulate(case="S2", seed=0, **task)
    print(f"one run (S2): rms_e = {run.rms_e:.5f}")
    certificate = L.certify(**task)
    print(f"certificate: |f| <= {certificate.drift_bound:.4g} on |x| <= 10, "
          f"|x_d| <= {certificate.reference_bound:.4g} (interval arithmetic), level {certificate.level}")

    env = VecNormalize(LyLAThermVecEnv(num_envs=4, seed=0, **task), norm_reward=False)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, verbose=0).learn(steps)
    env.training = False
    held_out = list(range(10_000, 10_000 + seeds))
    policy = run_episodes(Policy("PPO", model, env), task, held_out)
    zero = run_episodes(ConstantKT("kT = 0"), task, held_out)
    difference = paired(policy, zero)["steady_rms_e"]
    print(f"trained {model.num_timesteps} steps; steady-state RMS of |e|: PPO {policy.mean('steady_rms_e'):.5f}, "
          f"kT = 0 {zero.mean('steady_rms_e'):.5f}; paired difference {difference['mean']:+.2e} "
          f"[{difference['low']:+.2e}, {difference['high']:+.2e}] over {len(held_out)} held-out seeds")


if __name__ == "__main__":
    main()
