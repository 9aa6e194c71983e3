"""The README and the documentation site: short README, links that resolve, no history."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README_MAX_LINES = 150
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HISTORY = re.compile(r"issue [0-9]|this stop|last stop", re.IGNORECASE)
WORKING_HISTORY = re.compile(
    r"issue [0-9]|issue #?[0-9]|#[0-9]+\b|session|this stop|last stop", re.I
)


def _pages() -> list[Path]:
    """README.md and the site's own pages (not the figure tables and runs it links)."""
    pages = sorted(DOCS.glob("*.md")) + sorted((DOCS / "api").glob("*.md"))
    return [ROOT / "README.md", *pages]


def _relative_links(text: str) -> list[str]:
    text = re.sub(r"```.*?```", "", text, flags=re.DOTALL)  # code blocks hold no links
    links = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # absolute URLs and anchors on the same page
        links.append(target.split("#", 1)[0])
    return links


def test_readme_is_short():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, len(lines)


def test_readme_keeps_the_test_command_that_ci_reads():
    text = (ROOT / "README.md").read_text()
    after = text.split("<!-- test-command -->\n", 1)[1]
    assert after.startswith("```bash\n") and ".venv/bin/python -m pytest" in after.split("```")[1]


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_image_exists(page):
    missing = [
        link for link in _relative_links(page.read_text()) if not (page.parent / link).exists()
    ]
    assert not missing, missing


def test_no_working_history_in_readme_docs_or_site_config():
    texts = [ROOT / "README.md", ROOT / "mkdocs.yml", *DOCS.rglob("*.md")]
    found = []
    for path in texts:
        if "runs" in path.relative_to(ROOT).parts or path.name == "changelog.md":
            continue
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if HISTORY.search(line):
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not found, found


def test_changelog_names_no_issues_or_sessions():
    text = (DOCS / "changelog.md").read_text()
    assert not WORKING_HISTORY.findall(text)


def test_every_nav_page_exists():
    nav = re.findall(r"^\s*- [^:\n]+: (\S+\.md)$", (ROOT / "mkdocs.yml").read_text(), re.M)
    assert "index.md" in nav and "environment.md" in nav
    assert not [page for page in nav if not (DOCS / page).is_file()]


def test_environment_page_has_the_generated_spec_marker():
    assert "<!-- env-spec -->" in (DOCS / "environment.md").read_text()


@pytest.mark.slow
def test_the_readme_quick_start_runs(tmp_path, monkeypatch):
    pytest.importorskip("onnx")
    text = (ROOT / "README.md").read_text()
    code = text.split("## Quick start", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md quick start", "exec"), {"__name__": "quickstart"})
    assert (tmp_path / "out" / "quickstart" / "manifest.json").is_file()
