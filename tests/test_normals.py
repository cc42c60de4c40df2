"""The Wiener streams' normals against the exact distribution, and the lanes stream from Python.

Both streams (``noise_stream="sequential"``, the default, and ``"lanes"``) are tested on 10^7
draws: the Kolmogorov-Smirnov distance to the normal CDF, the first four moments, the
frequencies beyond 4 and 5 standard deviations (the lanes ziggurat's tail starts at r = 4.04, so
both come from its tail method), a chi-square over 200 equiprobable bins, and the correlation of
neighbouring slots, of the same lane one round apart, and across a fill's boundary. The seeds are
fixed, so each test has one outcome; each bound is a two-sided test at level 1e-4 or tighter
(``ALPHA``). The bit-level checks (every kernel equals the stream's definition) are the Rust
tests ``tests/normals.rs`` and ``tests/simd.rs``.
"""

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy import special, stats

import lylatherm_env as L
from lylatherm_env.reproduce import reproduce

N = 10_000_000
#: The level of every two-sided test here.
ALPHA = 1e-4
STREAMS = ["sequential", "lanes"]


def test_the_accepted_stream_names_are_the_engines():
    assert L.NOISE_STREAMS == tuple(STREAMS)
    with pytest.raises(L.UnknownNameError, match="noise_stream"):
        reproduce(seeds=1, out="/nonexistent/never-written", noise_stream="lane")


@pytest.fixture(scope="module", params=STREAMS)
def draws(request):
    return request.param, L.standard_normals(20261216, N, request.param)


def test_kolmogorov_smirnov_distance_to_the_normal(draws):
    stream, z = draws
    result = stats.kstest(z, "norm")
    assert result.pvalue > ALPHA, f"{stream}: D = {result.statistic:.2e}, p = {result.pvalue:.2e}"


def test_the_first_four_moments(draws):
    stream, z = draws
    mean, var = z.mean(), z.var()
    skew, kurt = stats.skew(z), stats.kurtosis(z)  # kurtosis: excess, 0 for the normal
    # Standard errors under the normal: 1, sqrt(2), sqrt(6), sqrt(24) over sqrt(N).
    bound = stats.norm.isf(ALPHA / 2) / np.sqrt(N)
    for name, value, se in [("mean", mean, 1.0), ("variance - 1", var - 1, 2**0.5),
                            ("skewness", skew, 6**0.5), ("excess kurtosis", kurt, 24**0.5)]:
        assert abs(value) < bound * se, f"{stream}: {name} = {value:.2e}"


@pytest.mark.parametrize("k", [4.0, 5.0])
def test_the_tails_beyond_4_and_5_sigma(draws, k):
    stream, z = draws
    expected = N * special.erfc(k / np.sqrt(2))  # P(|Z| > k) = erfc(k / sqrt 2)
    for side, count in [("both", np.count_nonzero(np.abs(z) > k)), ("upper", np.count_nonzero(z > k)),
                        ("lower", np.count_nonzero(z < -k))]:
        mean = expected if side == "both" else expected / 2
        p = 2 * min(stats.poisson.cdf(count, mean), stats.poisson.sf(count - 1, mean))
        assert p > ALPHA, f"{stream}: {count} draws beyond {k} sigma ({side}), {mean:.1f} expected"
    if k == 4.0:
        assert np.count_nonzero(np.abs(z) > k) > 500  # (633 expected: the tail method is exercised)


def test_chi_square_over_equiprobable_bins(draws):
    stream, z = draws
    edges = stats.norm.ppf(np.linspace(0, 1, 201)[1:-1])
    counts = np.bincount(np.searchsorted(edges, z), minlength=200)
    result = stats.chisquare(counts)
    assert result.pvalue > ALPHA, f"{stream}: chi2 = {result.statistic:.1f}"


def test_neighbouring_slots_and_lanes_are_uncorrelated(draws):
    stream, z = draws
    bound = stats.norm.isf(ALPHA / 2) / np.sqrt(N)
    for lag in [1, 2, 7, 8, 9, 16, 995]:  # 8: the same lane one round later
        r = np.corrcoef(z[:-lag], z[lag:])[0, 1]
        assert abs(r) < bound, f"{stream}: correlation {r:.2e} at lag {lag}"
    # Fills as the stepper makes them (995 per step): the slots of one step against the next's.
    steps = L.standard_normals(3, 995 * 2000, stream).reshape(2000, 995)
    r = np.corrcoef(steps[:-1].ravel(), steps[1:].ravel())[0, 1]
    assert abs(r) < stats.norm.isf(ALPHA / 2) / np.sqrt(steps[1:].size)


def test_the_lanes_ziggurat_table_is_the_generators_output():
    """The checked-in 1024-layer table is what ``scripts/tools/generate_ziggurat_table.py`` computes
    (mpmath at 60 digits); its properties are checked by the Rust tests."""
    script = Path(__file__).resolve().parents[1] / "scripts" / "tools" / "generate_ziggurat_table.py"
    subprocess.run([sys.executable, str(script), "--check"], check=True)


def test_the_streams_differ_and_repeat():
    a, b = L.standard_normals(1, 1000, "lanes"), L.standard_normals(1, 1000, "sequential")
    assert not np.array_equal(a, b)
    assert np.array_equal(a, L.standard_normals(1, 1000, "lanes"))
    assert not np.array_equal(a, L.standard_normals(2, 1000, "lanes"))


def test_bad_stream_names_and_sizes_are_refused():
    with pytest.raises(L.UnknownNameError, match='noise_stream.*"sequential", "lanes"'):
        L.standard_normals(1, 10, "fast")
    with pytest.raises(L.UnknownNameError, match="noise_stream"):
        L.simulate("paper", "S2", t_f=0.01, noise_stream="lane")
    with pytest.raises(L.LyLAThermError, match="normals"):
        L.standard_normals(1, 10**12)
    with pytest.raises(ValueError, match='"baseline", "avx2", "avx512"'):
        L.set_simd_level("sse9")


def test_a_run_under_the_lanes_stream_matches_the_other_in_distribution_not_in_bits():
    sequential = L.simulate("paper", "S2", seed=4, t_f=1.0)
    lanes = L.simulate("paper", "S2", seed=4, t_f=1.0, noise_stream="lanes")
    assert sequential.rms_e != lanes.rms_e
    assert abs(lanes.rms_e / sequential.rms_e - 1) < 0.1
    # S1 draws no noise: the two streams give the same run.
    s1 = [L.simulate("paper", "S1", seed=4, t_f=0.3, noise_stream=s) for s in STREAMS]
    assert np.array_equal(s1[0].final_weights, s1[1].final_weights)


def test_the_batch_equals_single_envs_under_the_lanes_stream():
    kwargs = {"noise_stream": "lanes", "t_f": 0.05, "control_interval": 0.01}
    batch = gym.make_vec("LyLATherm-v0", num_envs=3, vectorization_mode="vector_entry_point", threads=2, **kwargs)
    single = [gym.make("LyLATherm-v0", **kwargs) for _ in range(3)]
    obs, _ = batch.reset(seed=7)
    assert np.array_equal(obs, np.stack([env.reset(seed=7 + i)[0] for i, env in enumerate(single)]))
    rng = np.random.default_rng(0)
    for _ in range(4):
        action = rng.uniform(-1, 1, size=(3, 1)).astype(np.float32)
        obs, reward, _, _, _ = batch.step(action)
        for i, env in enumerate(single):
            o, r, _, _, _ = env.step(action[i])
            assert np.array_equal(obs[i], o) and reward[i] == r


CHILD = """
import json, sys
import lylatherm_env as L
out = {"level": L.simd_level()}
for stream in ["sequential", "lanes"]:
    r = L.simulate("paper", "S4", seed=2, t_f=0.2, noise_stream=stream)
    out[stream] = [r.rms_e.hex(), r.off_rms.hex(), float(r.final_weights.sum()).hex()]
out["normals"] = float(L.standard_normals(9, 100_003, "lanes").sum()).hex()
print(json.dumps(out))
"""


def test_a_bad_vector_level_in_the_environment_is_reported_and_ignored():
    env = {**os.environ, "LYLATHERM_SIMD": "avx3"}
    code = "import lylatherm_env as L; L.standard_normals(1, 8, 'lanes'); print(L.simd_level())"
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert 'LYLATHERM_SIMD = "avx3" is not a vector level' in done.stderr
    assert done.stdout.strip() == L.set_simd_level("avx512") == L.simd_level()


def test_every_vector_level_gives_the_same_bits():
    """The widest level this CPU has against the portable build, each in a fresh process
    (``LYLATHERM_SIMD`` is read at start-up), and switched at run time in this one."""
    import json

    results = {}
    for level in ["baseline", "avx2", "avx512"]:
        env = {**os.environ, "LYLATHERM_SIMD": level}
        done = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True)
        out = json.loads(done.stdout)
        results[out.pop("level")] = out
    widest = L.simd_level()
    # Every level this CPU has ran (a child asked for more runs at the widest), all the same bits.
    levels = ["baseline", "avx2", "avx512"]
    assert sorted(results) == sorted(levels[: levels.index(widest) + 1]), results
    assert len(set(map(str, results.values()))) == 1, results
    try:
        assert L.set_simd_level("baseline") == "baseline"
        portable = L.standard_normals(9, 100_003, "lanes")
        L.set_simd_level(widest)
        assert np.array_equal(portable, L.standard_normals(9, 100_003, "lanes"))
    finally:
        L.set_simd_level(widest)
