"""``scripts/convergence.py --short`` (the CI mode of the strong-convergence study): it runs, and
the orders it finds are those of Euler-Maruyama on this loop: about 1, since the diffusion of
theta depends on x and e, which carry no noise themselves (and on |theta| only through a small
ctheta), so the Milstein correction that would lower the strong order to 1/2 vanishes or is small."""

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "convergence.py"


def test_the_short_convergence_study_finds_order_one(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("convergence", SCRIPT)
    assert spec is not None and spec.loader is not None
    convergence = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(convergence)
    assert convergence.main(["--short", "--out", str(tmp_path / "out")]) == 0
    table = (tmp_path / "out" / "convergence.md").read_text()
    assert "| S1 | x |" in table and (tmp_path / "out" / "convergence.png").stat().st_size > 0
    result = convergence.study(["S1", "S2"], convergence.SHORT_STEPS, 0.05, 1, refinement=4)
    for case in ("S1", "S2"):
        for quantity in ("x", "theta"):
            entry = result["cases"][case][quantity]
            assert 0.8 < entry["order"] < 1.3, (case, quantity, entry)
            errors = [entry["errors"][dt] for dt in convergence.SHORT_STEPS]
            assert errors == sorted(errors, reverse=True)  # the error falls with the step
