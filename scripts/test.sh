#!/usr/bin/env bash
# Every test of the project: the Rust formatting and lints, the Rust core (cargo test), then the
# package built and installed with its test extras, lint and type checks, its type stubs checked
# against the compiled module, the docs site built strictly, pytest (with the examples and the
# studies in their short modes), and the packaging smoke test (scripts/tools/package_smoke.sh).
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo fmt --check, cargo clippy -D warnings"
cargo fmt --all --check
cargo clippy --workspace --all-targets --release -q -- -D warnings

echo "== cargo test (lylatherm-core)"
cargo test --release

echo "== pip install .[test,ray,rllib,docs]"
python3 -m pip install --quiet --disable-pip-version-check ".[test,ray,rllib,docs]"

echo "== ruff, mypy (the package's own code)"
python3 -m ruff check lylatherm_env scripts tests examples docs
python3 -m mypy lylatherm_env

# Run the Python tools from outside the repository so that the installed package (with its
# compiled _core) is imported, not the source folder.
root="$PWD"
cd /tmp
echo "== mypy.stubtest lylatherm_env._core"
python3 -m mypy.stubtest lylatherm_env._core

echo "== the docs site: mkdocs build --strict (warnings, broken links and anchors fail)"
site="$(mktemp -d)"
(cd "$root" && NO_MKDOCS_2_WARNING=1 mkdocs build --strict --quiet -d "$site")
rm -rf "$site"

echo "== pytest"
pytest "$root/tests" --rootdir "$root" -c "$root/pyproject.toml" -p no:cacheprovider

echo "== packaging: sdist, wheel, a wheel from the sdist, the wheel in a fresh venv"
bash "$root/scripts/tools/package_smoke.sh"
