#!/usr/bin/env bash
# Packaging: build the sdist and the wheel with maturin, build a wheel again from the sdist alone
# (the sdist is complete), install the wheel in a fresh virtual environment and smoke-test it
# there: Table 1's S1 row, the env, the native batch and the command line.
set -euo pipefail
cd "$(dirname "$0")/../.."
work="$(mktemp -d /tmp/lylatherm-package.XXXXXX)"
trap 'rm -rf "$work"' EXIT

maturin sdist --out "$work/dist" 2>&1 | tail -1
maturin build --release --out "$work/dist" 2>&1 | tail -1
python3 -m pip wheel --quiet --disable-pip-version-check --no-deps --wheel-dir "$work/from-sdist" "$work"/dist/*.tar.gz
ls "$work/from-sdist"/*.whl > /dev/null

python3 -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet --disable-pip-version-check "$work"/dist/*.whl
cd "$work"
"$work/venv/bin/python" - <<'PY'
import gymnasium as gym
import numpy as np
import lylatherm_env as L

r = L.simulate("published-code", "S1")
assert (round(r.final_e, 4), round(r.final_f, 4), round(r.off_rms, 4)) == (0.0734, 7.2575, 5.7432), r
env = gym.make("LyLATherm-v0")
env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
assert obs.shape == (19,) and np.isfinite(reward)
envs = gym.make_vec("LyLATherm-v0", num_envs=2, vectorization_mode="vector_entry_point")
envs.reset(seed=0)
assert envs.step(np.zeros((2, 1), np.float32))[0].shape == (2, 19)
print("smoke test passed:", L.__version__)
PY
"$work/venv/bin/lylatherm" --help > /dev/null
