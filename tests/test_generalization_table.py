"""docs/results.md's generalization table: what scripts/tools/generalization_table.py prints from the verdict."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_results_page_holds_the_table_the_script_prints() -> None:
    script = ROOT / "scripts/tools/generalization_table.py"
    spec = importlib.util.spec_from_file_location("generalization_table", script)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    report = json.loads((ROOT / "docs/data/generalization/verdict.json").read_text())
    printed = module.table(report)
    page = (ROOT / "docs/results.md").read_text()
    marker = ("<!-- generalization table: python3 scripts/tools/generalization_table.py "
              "docs/data/generalization/verdict.json -->\n")
    assert marker in page
    start = page.index(marker) + len(marker)
    assert page[start:start + len(printed)] == printed
    assert printed.count("\n") >= 12  # a header, a rule, eleven baselines and the score row
