"""The package's floors (docs/architecture.md): each module imports only floors below its own (or
its own package), nothing imports an entry point, and above the algorithms only the seam's package
``uavvlc.learn.algorithms`` is imported, never a family's module: the loop names no algorithm."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# (package or module, floor), the ground first; a module sits on its longest listed prefix's floor
FLOORS = (
    ("uavvlc", 0),
    ("uavvlc.config", 0),
    ("uavvlc.env", 1),
    ("uavvlc.matching", 2),
    ("uavvlc.policies", 3),
    ("uavvlc.learn.config", 4),
    ("uavvlc.learn.records", 5),
    ("uavvlc.learn.designs", 6),
    ("uavvlc.learn.networks", 7),
    ("uavvlc.learn.algorithms", 8),
    ("uavvlc.learn.compose", 9),
    ("uavvlc.learn.evaluation", 10),
    ("uavvlc.learn.run", 11),
    ("uavvlc.learn.seeds", 12),
    ("uavvlc.report", 13),
    ("uavvlc.bench", 13),
    ("uavvlc.train", 14),
    ("uavvlc.evaluate", 14),
    ("uavvlc.ladder", 14),
)
ENTRY_POINTS = ("uavvlc.train", "uavvlc.evaluate", "uavvlc.ladder")


def home(module: str) -> tuple[str, int]:
    matches = [(prefix, floor) for prefix, floor in FLOORS if module == prefix or module.startswith(prefix + ".")]
    return max(matches, key=lambda match: len(match[0]))


def imports() -> list[tuple[str, str]]:
    """Every ``(importer, imported)`` pair of the package's modules, function-level imports too."""
    pairs = []
    for path in sorted((ROOT / "uavvlc").rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("uavvlc"):
                pairs.append((module, node.module))
            elif isinstance(node, ast.Import):
                pairs += [(module, alias.name) for alias in node.names if alias.name.startswith("uavvlc")]
    return pairs


def test_every_import_goes_down_a_floor_or_stays_in_its_package():
    upward = []
    for importer, imported in imports():
        (own, floor), (other, other_floor) = home(importer), home(imported)
        if own != other and "uavvlc" not in (own, other) and other_floor >= floor:  # the root re-exports
            upward.append(f"{importer} -> {imported}")
    assert not upward, upward


def test_nothing_imports_an_entry_point():
    assert not [(a, b) for a, b in imports() if home(b)[0] in ENTRY_POINTS and home(a)[0] != home(b)[0]]


def test_the_loop_reaches_the_algorithms_through_the_seam_only():
    """Above the algorithms (evaluation, the loop, seeds, the report, the entry points), only the
    package ``uavvlc.learn.algorithms`` is imported (the benchmark of the paper's update aside)."""
    _, algorithms = home("uavvlc.learn.algorithms")
    named = [
        f"{a} -> {b}"
        for a, b in imports()
        if b.startswith("uavvlc.learn.algorithms.") and home(a)[1] > algorithms and not a.startswith("uavvlc.bench")
    ]
    assert not named, named
