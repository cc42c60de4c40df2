"""The Python package's layering (``docs/architecture.md``): a module imports only from its own
layer or below. Read off the sources with ``ast``: every import, at the top, inside functions and
classes, and under ``TYPE_CHECKING`` (where an upward import is allowed: it is never executed).

``LAYERS`` is the one list; ``docs/architecture.md`` shows it (checked below), and there are no
known exceptions. The Rust core's layering is ``rust/lylatherm-core/tests/layering.rs``.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "lylatherm_env"

#: The layers, lowest first: (room, what it is, its modules). A name is a module or a package
#: (``tasks`` is every module of ``lylatherm_env/tasks/``); ``lylatherm_env`` is the package's
#: face (``__init__.py``). A module may import from its own layer and the layers below.
LAYERS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("core", "the compiled engine and the checks of its inputs", ("_core", "_validation")),
    ("foundations", "values and helpers every room shares",
     ("statistics", "presets", "outputs", "limits", "published", "certificate", "_help", "settings", "threads",
      "plotting", "plants")),
    ("tasks", "the task both environments share: actions, reward, cost, observation, info", ("tasks",)),
    ("envs", "the single and the native batched environment, and their registration", ("envs", "registration")),
    ("integrations", "the framework adapters, whole scripted runs, the UUB study and the package's face",
     ("integrations", "sb3", "safety", "rollout", "uub", "lylatherm_env")),
    ("learning", "training, evaluating and judging policies; reproducing the paper", ("learning", "reproduce")),
    ("commands", "the command line: one module per subcommand and their table", ("commands", "cli", "__main__")),
)


def module_names() -> list[str]:
    """Every module of the package, dotted (``lylatherm_env.tasks.task``), the stub included."""
    names = []
    for path in sorted(PACKAGE.rglob("*.py*")):
        if path.suffix not in (".py", ".pyi") or "__pycache__" in path.parts:
            continue
        parts = path.relative_to(ROOT).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def layer_of(module: str) -> int:
    """The layer of a dotted module name: its longest listed prefix's."""
    inner = module.removeprefix("lylatherm_env").removeprefix(".") or "lylatherm_env"
    for index, (_, _, names) in enumerate(LAYERS):
        for name in names:
            if inner == name or inner.startswith(f"{name}."):
                return index
    raise AssertionError(f"{module} is in no layer: add it to LAYERS in tests/test_layering.py "
                         "(and docs/architecture.md)")


def is_type_checking(test: ast.expr) -> bool:
    """Whether an ``if`` tests ``TYPE_CHECKING`` (or ``typing.TYPE_CHECKING``)."""
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports(path: Path, module: str, modules: set[str]) -> list[tuple[str, int, bool]]:
    """``(imported module, line, under TYPE_CHECKING)`` for every package import in ``path``."""
    package = module if path.stem == "__init__" else module.rpartition(".")[0]
    found = []

    def target(name: str) -> str:
        return name if name in modules else name.rpartition(".")[0] if name.rpartition(".")[0] in modules else name

    def visit(node: ast.AST, typing_only: bool) -> None:
        if isinstance(node, ast.If) and is_type_checking(node.test):
            for child in node.body:
                visit(child, True)
            for child in node.orelse:
                visit(child, typing_only)
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "lylatherm_env":
                    found.append((target(alias.name), node.lineno, typing_only))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            if base.split(".")[0] == "lylatherm_env":
                for alias in node.names:
                    # ``from lylatherm_env import _core`` imports the module, not the face.
                    sub = f"{base}.{alias.name}"
                    found.append((sub if sub in modules else base, node.lineno, typing_only))
        for child in ast.iter_child_nodes(node):
            visit(child, typing_only)

    visit(ast.parse(path.read_text(), str(path)), False)
    return found


def path_of(module: str) -> Path:
    """The source of a dotted module name."""
    relative = Path(*module.split("."))
    for candidate in (ROOT / relative / "__init__.py", ROOT / f"{relative}.py", ROOT / f"{relative}.pyi"):
        if candidate.exists():
            return candidate
    raise FileNotFoundError(module)


def all_imports() -> list[tuple[str, str, int, bool]]:
    """``(module, imported module, line, under TYPE_CHECKING)`` over the whole package."""
    modules = set(module_names())
    return [(module, used, line, typing_only) for module in sorted(modules) if not module.endswith("_core")
            for used, line, typing_only in imports(path_of(module), module, modules)]


def test_every_module_is_in_a_layer():
    for module in module_names():
        layer_of(module)


def test_every_import_goes_to_its_own_layer_or_below():
    upward = []
    for module, used, line, typing_only in all_imports():
        if not typing_only and layer_of(used) > layer_of(module):
            upward.append(f"{path_of(module).relative_to(ROOT)}:{line}: {module} ({LAYERS[layer_of(module)][0]}) "
                          f"imports {used} ({LAYERS[layer_of(used)][0]})")
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_the_reader_sees_every_kind_of_import(tmp_path):
    """The reader finds imports at the top, in functions and under TYPE_CHECKING, relative ones too."""
    source = tmp_path / "probe.py"
    source.write_text("from typing import TYPE_CHECKING\nimport lylatherm_env.tasks.task\n"
                      "from lylatherm_env import _core, LyLAThermError\nfrom . import rollout\n"
                      "if TYPE_CHECKING:\n    from lylatherm_env.cli import main\n"
                      "def f():\n    from lylatherm_env.learning import training\n")
    modules = set(module_names())
    found = imports(source, "lylatherm_env.probe", modules)
    assert found == [("lylatherm_env.tasks.task", 2, False), ("lylatherm_env._core", 3, False),
                     ("lylatherm_env", 3, False), ("lylatherm_env.rollout", 4, False),
                     ("lylatherm_env.cli", 6, True), ("lylatherm_env.learning.training", 8, False)]
    # An upward import in a function is one: the cli is above the tasks.
    assert layer_of("lylatherm_env.learning.training") > layer_of("lylatherm_env.tasks.task")


def test_no_command_imports_another():
    crossing = [f"{module} imports {used}" for module, used, _, _ in all_imports()
                if module.startswith("lylatherm_env.commands.") and used.startswith("lylatherm_env.commands.")
                and used != module]
    assert not crossing, crossing


def test_no_module_is_over_400_lines():
    long = [f"{path.relative_to(ROOT)}: {len(path.read_text().splitlines())}" for path in PACKAGE.rglob("*.py")
            if len(path.read_text().splitlines()) > 400]
    assert not long, long


def layer_table() -> str:
    """The layer list as ``docs/architecture.md`` shows it: a Markdown table, highest layer first."""
    rows = ["| layer | room | modules | may import, besides its own layer |", "|---|---|---|---|"]
    for index in reversed(range(len(LAYERS))):
        room, what, names = LAYERS[index]
        shown = ", ".join(f"`{name}/`" if (PACKAGE / name).is_dir() else f"`{name}`" for name in names)
        below = ", ".join(LAYERS[i][0] for i in reversed(range(index))) or "nothing else"
        rows.append(f"| {index} | {room}: {what} | {shown} | {below} |")
    return "\n".join(rows)


def test_the_architecture_page_shows_this_layer_list():
    page = (ROOT / "docs" / "architecture.md").read_text()
    assert layer_table() in page, "docs/architecture.md's Python table differs from LAYERS:\n" + layer_table()


def test_the_architecture_page_shows_the_rust_layers():
    """The Rust table of ``docs/architecture.md`` lists the layers of ``tests/layering.rs``."""
    source = (ROOT / "rust" / "lylatherm-core" / "tests" / "layering.rs").read_text()
    block = source[source.index("const LAYERS"):source.index("];", source.index("const LAYERS"))]
    rust = [re.findall(r'"(\w+)"', line) for line in block.splitlines() if line.strip().startswith("&[")]
    page = (ROOT / "docs" / "architecture.md").read_text()
    for index, names in enumerate(rust):
        row = f"| {index} | {', '.join(f'`{n}`' for n in names)} |"
        assert row in page, f"docs/architecture.md lacks the Rust row {row}"


@pytest.mark.parametrize("old, new", [
    ("lylatherm_env.sb3", "lylatherm_env.integrations.sb3"),
    ("lylatherm_env.safety", "lylatherm_env.integrations.safety"),
    ("lylatherm_env.learning.rllib", "lylatherm_env.integrations.rllib"),
    ("lylatherm_env.learning.threads", "lylatherm_env.threads"),
    ("lylatherm_env.reproduce.statistics", "lylatherm_env.statistics"),
    ("lylatherm_env.learning.command", "lylatherm_env.learning.options"),
])
def test_an_old_import_path_still_works_and_warns(old, new):
    import importlib
    import sys

    if old.endswith("sb3"):
        pytest.importorskip("stable_baselines3")
    moved = importlib.import_module(new)
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=re.escape(old)):
        shim = importlib.import_module(old)
    names = getattr(moved, "__all__", None) or [n for n in vars(shim) if not n.startswith("_")]
    for name in names:
        if hasattr(moved, name) and name != "warnings":
            assert getattr(shim, name) is getattr(moved, name), f"{old}.{name}"
    assert names and all(hasattr(shim, name) for name in getattr(shim, "__all__", names))
