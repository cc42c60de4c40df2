"""The type stubs agree with the compiled core: the generated field blocks of ``_core.pyi`` match
the core's schemas (stubtest checks that every name exists; this checks the field lists and
their types), and each typed record's values have the types the stub gives them."""

import subprocess
import sys
from pathlib import Path

import numpy as np

import lylatherm_env as L

ROOT = Path(__file__).resolve().parent.parent


def test_the_generated_stub_blocks_are_up_to_date():
    check = subprocess.run([sys.executable, str(ROOT / "scripts" / "tools" / "generate_stubs.py"), "--check"],
                           capture_output=True, text=True, cwd="/")
    assert check.returncode == 0, check.stderr


PYTHON_TYPES = {
    "float": float, "int": int, "bool": bool, "str": str,
    "npt.NDArray[np.float64]": np.ndarray, "npt.NDArray[np.int64]": np.ndarray,
    "npt.NDArray[np.bool_]": np.ndarray, "Divergence | None": (L._core.Divergence, type(None)),
    "Trajectories | None": (L._core.Trajectories, type(None)), "Config": L.Config,
    "list[str]": list, "dict[str, str]": dict,
}


def check(record, schema):
    for name, annotation in schema:
        value = getattr(record, name)
        assert isinstance(value, PYTHON_TYPES[annotation]), (type(record).__name__, name, annotation, value)
        if annotation.startswith("npt.NDArray"):
            dtype = np.dtype(annotation[len("npt.NDArray[np."):-1].rstrip("_"))
            assert value.dtype == dtype, (name, value.dtype)


def test_every_record_value_has_the_type_its_stub_declares():
    schemas = L._core.RECORD_SCHEMAS
    r = L.simulate("paper", "S2", k_t=100.0, seed=1, t_f=0.05, record_stride=5)
    assert r.divergence is not None
    check(r, schemas["RunResult"])
    check(r.trajectories, schemas["Trajectories"])
    check(r.divergence, schemas["Divergence"])
    check(L.certify("paper", case="S2"), schemas["Certificate"])
    run = L._core.Simulation(L.resolve_config("paper", t_f=0.01), 1)
    check(run.advance(5, 0.01, (9.0, 0.0, 0.0, 0.0)), schemas["IntervalReport"])
    check(run.totals(), schemas["Totals"])
    batch = L._core.SimulationBatch(L.resolve_config("paper", t_f=0.01), 2, 1)
    batch.reset(0, 1)
    batch.reset(1, 2)
    report = batch.advance(5, np.zeros(2), np.zeros((2, 4)), np.ones(2, bool))
    check(report, schemas["BatchReport"])
