"""Every doc stands on the repository alone: no path outside it, every relative link resolves."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = sorted(
    p for p in [*ROOT.glob("*.md"), *ROOT.glob("docs/**/*.md"), *ROOT.glob("rules/*.md"),
                *ROOT.glob("examples/**/*.md")]
    if ".git" not in p.parts
)
# Absolute paths of this machine, not of a user's: a shared folder, a home, a scratch dir.
OUTSIDE = re.compile(r"(?<![\w.])/(?:work|home|root|tmp|opt|mnt)/[\w./-]+")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


@pytest.mark.parametrize("page", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_doc_refers_to_files_outside_the_repository(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    assert OUTSIDE.findall(text) == []
    for target in LINK.findall(text):
        if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
            continue
        assert (page.parent / target).exists(), f"{page.name} links to missing {target}"


def test_the_paper_and_semantics_are_summarised_with_their_licence() -> None:
    paper = (ROOT / "docs" / "paper.md").read_text(encoding="utf-8")
    semantics = (ROOT / "docs" / "semantics.md").read_text(encoding="utf-8")
    assert "10.5281/zenodo.17449923" in paper and "Apache-2.0" in paper
    assert "Apache-2.0" in semantics and "every activation counts" in semantics.lower()
    architecture = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert "](paper.md)" in architecture and "](semantics.md)" in architecture
