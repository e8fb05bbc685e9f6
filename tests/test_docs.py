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
