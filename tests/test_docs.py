"""The layout table of docs/architecture.md matches the tree: every module listed, every listed path there."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def layout_rows() -> list[str]:
    text = (ROOT / "docs" / "architecture.md").read_text().split("## Layout", 1)[1]
    return re.findall(r"^\| `([^`]+)` \|", text, flags=re.M)


def test_every_listed_path_exists():
    rows = layout_rows()
    assert rows
    for path in rows:
        assert (ROOT / path).exists(), path


def test_every_module_and_top_level_entry_is_listed():
    rows = set(layout_rows())
    for module in sorted((ROOT / "uavvlc").rglob("*.py")):
        relative = module.relative_to(ROOT).as_posix()
        folder = module.parent.relative_to(ROOT).as_posix() + "/"
        if module.name in ("__init__.py", "__main__.py") and module.parent.name != "uavvlc":
            assert relative in rows or folder in rows or any(r.startswith(folder) for r in rows), relative
        elif module.name not in ("__init__.py", "__main__.py"):
            assert relative in rows or folder in rows, relative
    for entry in ("conf/", "tests/", "scripts/", "docs/", ".ci/", "pyproject.toml"):
        assert entry in rows, entry


LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def slug(heading: str) -> str:
    """GitHub's anchor of a markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    return {slug(m.group(1)) for m in re.finditer(r"^#+ (.+)$", path.read_text(), flags=re.M)}


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def test_every_relative_link_of_the_readme_and_docs_resolves_in_the_clone():
    broken = []
    for page in pages():
        for target in LINK.findall(page.read_text()):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            file, _, anchor = target.partition("#")
            path = (page.parent / file).resolve()
            if not path.exists() or ROOT not in path.parents:
                broken.append(f"{page.relative_to(ROOT)}: {target}")
            elif anchor and path.suffix == ".md" and anchor not in anchors(path):
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such heading)")
    assert not broken, broken


def test_the_readme_is_a_front_door():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    assert "<!-- ci:main-command -->" in text and "<!-- ci:test-command -->" in text
    for page in pages():  # a user's clone has no folder beside the project
        assert "../shared" not in page.read_text() and "SPEC.md" not in page.read_text(), page
