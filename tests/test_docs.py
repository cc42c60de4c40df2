"""The documentation: the generated task pages are current; every relative link of the README,
the changelog, ``scripts/README.md``, ``runs/README.md`` and the docs pages names a file that
exists and, for a Markdown page, a heading it has (the docs site's own build, ``mkdocs build
--strict`` in ``scripts/test.sh``, checks the site's links and anchors again)."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LINK = re.compile(r"\]\(([^)\s]+)\)")


def slug(heading: str) -> str:
    """The anchor of a heading as the docs site makes it (Python-Markdown's ``toc`` slugify, which
    gives GitHub's anchors for the headings used here)."""
    from markdown.extensions.toc import slugify

    return slugify(re.sub(r"[`*]", "", heading).strip(), "-")


def anchors(page: Path) -> set[str]:
    in_code, found = False, set()
    for line in page.read_text().splitlines():
        if line.startswith("```"):
            in_code = not in_code
        elif not in_code and line.startswith("#"):
            found.add(slug(line.lstrip("#")))
    return found


def documents() -> list[Path]:
    return [ROOT / "README.md", ROOT / "CHANGELOG.md", ROOT / "scripts" / "README.md", ROOT / "runs" / "README.md",
            *sorted((ROOT / "docs").rglob("*.md"))]


def test_the_generated_task_pages_are_up_to_date():
    check = subprocess.run([sys.executable, str(ROOT / "scripts" / "tools" / "generate_docs.py"), "--check"],
                           capture_output=True, text=True, cwd="/")
    assert check.returncode == 0, check.stderr


@pytest.mark.parametrize("document", documents(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(document):
    broken = []
    for target in LINK.findall(document.read_text()):
        if re.match(r"[a-z]+:", target):
            continue  # an external address: not fetched here
        path, _, anchor = target.partition("#")
        resolved = (document.parent / path).resolve() if path else document
        if not resolved.exists():
            broken.append(f"{target}: no such file")
        elif anchor and resolved.suffix == ".md" and anchor not in anchors(resolved):
            broken.append(f"{target}: no heading with anchor #{anchor}")
    assert not broken, broken


def test_the_anchor_rule_matches_the_headings_it_is_used_on():
    assert slug(" 3. The certificate, the admissible set and the shield") == \
        "3-the-certificate-the-admissible-set-and-the-shield"
    assert slug("Step size (paper preset, published initial weights, seed 0)") == \
        "step-size-paper-preset-published-initial-weights-seed-0"


def speed_table(text: str) -> list[str]:
    start = text.index("| what | command | now |")
    rows = []
    for line in text[start:].splitlines():
        if not line.startswith("|"):
            break
        rows.append(line)
    return rows


def test_the_readmes_speed_headlines_are_rows_of_the_docs_sites_table():
    """The README gives a few headline figures and sends to docs/engine.md for the table: each
    headline figure must be in that table."""
    readme = (ROOT / "README.md").read_text()
    table = "\n".join(speed_table((ROOT / "docs" / "engine.md").read_text()))
    section = readme[readme.index("## Speed"):]
    section = section[:section.index("\n## ", 1)]
    figures = re.findall(r"\d+\.\d+(?:-\d+\.\d+)?|\d+-\d+", section)
    assert len(figures) >= 6, figures
    for figure in figures:
        assert figure in table, figure
    assert "docs/engine.md" in section


#: A figure: a number with a decimal point or of three digits and more, a range of them
#: (``430-449``), with its sign and exponent. Digits inside names (``LyLATherm-v0``, ``S2``,
#: ``vdp-ring-10``, ``4099560``) are not figures: a figure starts after a space or bracket.
FIGURE = re.compile(r"(?<![\w.\-/])[-+]?\d+(?:,\d{3})*(?:\.\d+)?(?:e-?\d+)?(?:-\d+(?:\.\d+)?)?%?")


def prose(text: str) -> str:
    """The text outside fenced code blocks (the API example's printed values are checked by the
    tests of the API, not by the docs)."""
    return re.sub(r"```.*?```", "", text, flags=re.S)


def figures(text: str) -> list[str]:
    found = []
    for figure in FIGURE.findall(prose(text)):
        bare = figure.lstrip("+").rstrip("%")
        digits = re.sub(r"\D", "", bare.split("e")[0])
        if "." in bare or len(digits) >= 3 or re.fullmatch(r"-?\d+-\d+", bare):
            found.append(bare)
    return found


def test_every_figure_the_readme_quotes_is_in_the_docs():
    """The README summarises; the docs pages hold the figures with their commands. Every figure
    the README quotes (outside its code) must be written the same way in some docs page, so a
    figure that changes in the docs cannot stay behind in the README."""
    docs = "\n".join(page.read_text() for page in sorted((ROOT / "docs").rglob("*.md")))
    quoted = figures((ROOT / "README.md").read_text())
    assert len(quoted) >= 40, quoted  # the results summary, the task table, the speed headlines
    missing = sorted({figure for figure in quoted if figure not in docs})
    assert not missing, f"figures of the README that no docs page has: {missing}"


def test_the_figure_rule_finds_figures_and_leaves_names():
    assert figures("46.0% [44.5, 47.5], 430-449 env steps/s, -1.1e-4, +0.097 and 60,000 steps") == [
        "46.0", "44.5", "47.5", "430-449", "-1.1e-4", "0.097", "60,000"]
    assert figures("LyLATherm-v0, S2, vdp-ring-10, docs/results.md, 2 cores, 16 seeds, `x` 4099560") == ["4099560"]
    assert figures("```python\nprint(0.0734)\n```") == []


def test_the_site_searches_when_opened_from_files(tmp_path):
    """mkdocs-material's offline plugin: the search index ships as a script the page loads from
    file:// (a browser refuses to fetch search_index.json there, so the search box never showed)."""
    pytest.importorskip("mkdocs")
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    subprocess.run([sys.executable, "-m", "mkdocs", "build", "--quiet", "-d", str(site)], cwd=ROOT, check=True,
                   env=env, timeout=300)
    # The index as a script that defines it (what a page opened from file:// can load) ...
    assert (site / "search" / "search_index.js").read_text().startswith("var __index = {")
    # ... and links to files, not to folders a browser would list instead of opening.
    index = (site / "index.html").read_text()
    assert 'href="model.html"' in index and 'href="model/"' not in index
