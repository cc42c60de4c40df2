"""Time of one ``rgb_array`` frame of ``LyLATherm-v0`` after a 300-interval episode (the render
history is full): the median and the fastest of 20 frames.

    python3 scripts/benchmarks/bench_render.py
"""

import time

import numpy as np

import lylatherm_env as L

env = L.LyLAThermEnv(render_mode="rgb_array", t_f=30.0)
env.reset(seed=0)
rng = np.random.default_rng(0)
for _ in range(300):
    env.step(rng.uniform(-1, 1, 1).astype(np.float32))
env.render()
times = []
for _ in range(20):
    start = time.perf_counter()
    env.render()
    times.append(time.perf_counter() - start)
print(f"{1000 * np.median(times):.2f} ms median, {1000 * min(times):.2f} ms fastest")
