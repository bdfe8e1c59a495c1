"""The docs stay true to the repository: every relative link in the README, the changelog and
docs/ points at a file of the repository, and every ``#anchor`` at a heading of the file it
names (GitHub's rule: the heading in lower case, punctuation dropped, spaces as hyphens); and
docs/design.md's package table lists every subpackage on the floors that
tests/test_architecture.py checks."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted([ROOT / "README.md", ROOT / "CHANGELOG.md", *(ROOT / "docs").glob("*.md")])
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _anchor(heading: str) -> str:
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    return {_anchor(m) for m in re.findall(r"^#{1,6} (.+)$", text, flags=re.M)}


def _links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    return [t for t in LINK.findall(text) if not re.match(r"[a-z]+:", t)]


@pytest.mark.parametrize("page", [p for p in PAGES if p.exists()], ids=lambda p: p.name)
def test_every_relative_link_resolves(page):
    broken = []
    for target in _links(page):
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            broken.append(target)
        elif anchor and file.suffix == ".md" and anchor not in _anchors(file):
            broken.append(target)
    assert broken == []


def test_the_anchor_rule_on_known_headings():
    assert _anchor("`gesturegen serve`") == "gesturegen-serve"
    assert _anchor("Held-out quality: the model's own checks") == "held-out-quality-the-models-own-checks"
    assert _anchor("SMPL-X motion (BEAT2, AMASS)") == "smpl-x-motion-beat2-amass"


def test_the_design_package_table_is_the_architecture_tests_floors():
    from test_architecture import FLOORS, PACKAGE

    text = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    layout = text[text.index("## Package layout"):]
    layout = layout[:layout.index("\n## ", 1)]           # that section only: other tables have numbered rows
    rows = re.findall(r"^\| (\d+) \| ([^|]+) \|", layout, flags=re.M)
    floors = tuple(
        tuple("gesturegen" if unit == "the package root" else unit.strip("`")
              for unit in (u.strip() for u in units.split(",")))
        for _, units in rows
    )
    assert [int(n) for n, _ in rows] == list(range(len(rows)))
    assert floors == FLOORS
    subpackages = {p.parent.name for p in PACKAGE.glob("*/__init__.py")}
    assert subpackages <= {unit for units in floors for unit in units}
