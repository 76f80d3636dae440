"""The documentation: the README stays a front door, and every relative link in it, in
``docs/*.md`` and in the notebooks' markdown resolves to a file of the repository."""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import nbformat
import pytest

from paper_repro.paths import NOTEBOOKS_DIR, REPO_ROOT

DOCS = sorted((REPO_ROOT / "docs").glob("*.md"))
PAGES = [REPO_ROOT / "README.md", *DOCS]
NOTEBOOKS = sorted(NOTEBOOKS_DIR.glob("*.ipynb"))
# [text](target) and ![alt](target), the target up to a space or the closing parenthesis.
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
# Code spans and fenced blocks hold no links (``a[i](x)`` is code, not a link).
CODE = re.compile(r"```.*?```|`[^`\n]*`", re.S)
MAX_README_LINES = 300


def relative_links(markdown: str) -> list[str]:
    """The link targets of ``markdown`` that name a file of the repository (no scheme, no
    bare ``#anchor``), without their ``#anchor``."""
    targets = LINK.findall(CODE.sub("", markdown))
    return [unquote(t.split("#", 1)[0]) for t in targets if not re.match(r"[a-z][a-z0-9+.-]*:|#", t)]


def test_relative_links_finds_files_not_urls_code_or_anchors():
    text = ("see [a](docs/a.md#x), ![b](../figures/b.png), [c](https://x.org/c.md), [d](#d), "
            "[e](mailto:e@x), `[f](f.md)`\n```\n[g](g.md)\n```\n[h](h%20i.md \"title\")")
    assert relative_links(text) == ["docs/a.md", "../figures/b.png", "h i.md"]


def test_readme_is_a_front_door():
    lines = (REPO_ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) < MAX_README_LINES, f"README.md has {len(lines)} lines: move detail into docs/"


def test_readme_links_every_docs_page():
    linked = {(REPO_ROOT / t).resolve() for t in relative_links((REPO_ROOT / "README.md").read_text(encoding="utf-8"))}
    assert DOCS, "docs/ holds the pages the README links"
    missing = [p.name for p in DOCS if p.resolve() not in linked]
    assert not missing, f"README.md does not link {missing}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(REPO_ROOT).as_posix())
def test_markdown_links_resolve(page):
    broken = [t for t in relative_links(page.read_text(encoding="utf-8")) if not (page.parent / t).exists()]
    assert not broken, f"{page.name}: links to missing files {broken}"


def anchors(page: Path) -> set[str]:
    """The anchors a code host gives the headings of a markdown page (GitHub's rule: lower
    case, punctuation dropped, spaces to hyphens)."""
    headings = re.findall(r"^#+\s+(.+?)\s*$", CODE.sub("", page.read_text(encoding="utf-8")), re.M)
    return {re.sub(r"[^\w\- ]", "", h.lower()).replace(" ", "-") for h in headings}


def test_anchors_follow_the_code_hosts_rule(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# Citation and licence\n\n## A dataset's identity\n```\n# not a heading\n```\n")
    assert anchors(page) == {"citation-and-licence", "a-datasets-identity"}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(REPO_ROOT).as_posix())
def test_markdown_anchors_resolve(page):
    text = CODE.sub("", page.read_text(encoding="utf-8"))
    broken = []
    for target in LINK.findall(text):
        path, _, anchor = target.partition("#")
        if anchor and not re.match(r"[a-z][a-z0-9+.-]*:", path) and (path == "" or path.endswith(".md")):
            if anchor not in anchors(page.parent / path if path else page):
                broken.append(target)
    assert not broken, f"{page.name}: links to missing headings {broken}"


@pytest.mark.parametrize("page", DOCS, ids=lambda p: p.name)
def test_docs_page_says_its_purpose_and_links_back(page):
    lines = page.read_text(encoding="utf-8").splitlines()
    assert lines[0].startswith("# "), f"{page.name}: opens with its title"
    assert "](../README.md)" in lines[2], f"{page.name}: the line under the title links back to the README"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_links_resolve(path):
    nb = nbformat.read(path, as_version=4)
    markdown = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    broken = [t for t in relative_links(markdown) if not (path.parent / t).exists()]
    assert not broken, f"{path.name}: links to missing files {broken}"
