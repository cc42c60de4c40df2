"""The configuration field ``math_library``: ``"portable"`` gives the same bits on every platform.

With ``math_library="system"`` (the default) the plants, the references, the scenario ingredients,
the tanh activation and the normals' slow paths call the platform's libm, and glibc picks other
code for ``sin``, ``exp`` and the rest on a CPU without AVX2 and FMA: the bits move. With
``"portable"`` they call the ``libm`` crate compiled into the engine. ``PORTABLE_BITS`` are that
mode's results, recorded on x86-64 Linux (glibc, AVX-512) when the field was added: any platform,
CPU or vector level must give exactly these bits. Under glibc's other code paths
(``GLIBC_TUNABLES`` masking AVX2 and FMA) the portable runs must not move either.
"""

import json
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import lylatherm_env as L

RUNS = {
    "S1/1": dict(preset="paper", case="S1", seed=1, t_f=1.0),
    "S2/1": dict(preset="paper", case="S2", seed=1, t_f=1.0),
    "S4/7": dict(preset="paper", case="S4", seed=7, t_f=1.0),
    "S2/1 lanes": dict(preset="paper", case="S2", seed=1, t_f=1.0, noise_stream="lanes"),
    "lorenz S2/3": dict(preset="paper", case="S2", seed=3, t_f=1.0, plant="lorenz"),
    "scenario S2/5": dict(
        preset="paper",
        case="S2",
        seed=5,
        t_f=1.0,
        disturbance_rate=1.0,
        disturbance_noise_std=0.02,
        sensor_noise_std=0.001,
        weight_scale_range=(0.8, 1.2),
    ),
    "published S1": dict(preset="published-code", case="S1", t_f=2.0, off_trajectory_after_update=None),
}

#: ``rms_e``, ``final_e`` and ``off_rms`` of each run under ``math_library="portable"``.
PORTABLE_BITS = {
    "S1/1": ("0x1.327d042876645p-2", "0x1.197abfb6af5e5p-4", "0x1.554eeb8a45c9ep+2"),
    "S2/1": ("0x1.8c5cb798db53bp-3", "0x1.f32cca1554426p-6", "0x1.57f0651c34b39p+2"),
    "S4/7": ("0x1.7464130ffaa75p-3", "0x1.c406864c22b89p-6", "0x1.58ce4c1459d34p+2"),
    "S2/1 lanes": ("0x1.8c4d1f367df7fp-3", "0x1.f4b0418f841b5p-6", "0x1.52a1cf06c4364p+2"),
    "lorenz S2/3": ("0x1.e8e6b506450a8p-5", "0x1.329a0b390199fp-7", "0x1.2da4bbf7a9c49p+3"),
    "scenario S2/5": ("0x1.851167b35ca99p-3", "0x1.79f96f74c3942p-5", "0x1.23ee18ea62e11p+4"),
    "published S1": ("0x1.408b908038930p-2", "0x1.eb569e8cc3823p-4", "0x1.73ec913123f22p+2"),
}

#: glibc without its AVX2 and FMA variants of the elementary functions.
NO_FMA = "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX2_Usable,-FMA_Usable,-AVX512F"


def run_bits(name, math_library="portable"):
    kwargs = dict(RUNS[name])
    preset, case = kwargs.pop("preset"), kwargs.pop("case")
    r = L.simulate(preset, case, math_library=math_library, **kwargs)
    return (float(r.rms_e).hex(), float(r.final_e).hex(), float(r.off_rms).hex())


@pytest.mark.parametrize("name", sorted(RUNS))
def test_the_portable_library_gives_the_recorded_bits(name):
    assert run_bits(name) == PORTABLE_BITS[name]


def test_the_portable_bits_do_not_move_under_glibcs_other_code_paths():
    """Fresh processes, with glibc's AVX2/FMA variants masked and at the baseline vector level."""
    here = os.path.dirname(os.path.abspath(__file__))
    code = (
        f"import json, sys; sys.path.insert(0, {here!r}); import test_math_library as t; "
        "print(json.dumps({name: t.run_bits(name) for name in t.RUNS}))"
    )
    for extra in ({"GLIBC_TUNABLES": NO_FMA}, {"LYLATHERM_SIMD": "baseline"}):
        env = {**os.environ, **extra}
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        got = {name: tuple(bits) for name, bits in json.loads(done.stdout).items()}
        assert got == PORTABLE_BITS, extra


def test_the_two_libraries_give_the_same_figures_to_rounding():
    """The closed loop damps rounding differences: over the paper's whole 30 s the two
    libraries' runs agree to about 1e-15, so every recorded figure holds under either."""
    for case in ("S1", "S2", "S4"):
        system = L.simulate("paper", case, seed=1)
        portable = L.simulate("paper", case, seed=1, math_library="portable")
        for field in ("rms_e", "final_e", "rms_f", "off_rms"):
            a, b = getattr(system, field), getattr(portable, field)
            assert abs(a - b) <= 1e-12 * abs(a), (case, field, a, b)
    assert run_bits("S2/1", "system") != PORTABLE_BITS["S2/1"]


def test_the_default_is_the_system_library_and_bad_names_are_refused():
    assert L.Config("paper").math_library == "system"
    with pytest.raises(L.UnknownNameError, match="math_library"):
        L.simulate("paper", "S1", t_f=0.01, math_library="musl")


def test_the_environments_take_the_field():
    env = gym.make("LyLATherm-v0", math_library="portable")
    obs, _ = env.reset(seed=3)
    for _ in range(3):
        obs, *_ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert np.all(np.isfinite(obs))
    env.close()
