"""Every key's meaning where a user looks (``uavvlc/learn/compose/keys.py``): docs/keys.md is the
dataclasses' comments, every key has one, and each entry point's ``--help`` says where it is and
lists only the options of ``conf/`` (no schema entries)."""

import subprocess
import sys

import pytest

from uavvlc.learn.compose.keys import field_comments, reference
from uavvlc.learn.config import CONF_DIR

ROOT = CONF_DIR.parent


def test_docs_keys_is_the_reference_of_the_dataclasses():
    made = reference()
    assert (ROOT / "docs" / "keys.md").read_text() == made, "run: python -m uavvlc.learn.compose.keys > docs/keys.md"


def test_every_key_has_a_meaning():
    rows = [line for line in reference().splitlines() if line.startswith("| `")]
    assert len(rows) > 140
    assert [row for row in rows if row.endswith("|  |")] == []


def test_field_comments_reads_trailing_and_leading_comments():
    from dataclasses import dataclass

    @dataclass
    class Example:
        # --- a heading, not a meaning
        first: int = 1  # the first
        # said above,
        # on two lines
        second: float = 2.0
        third: str = "x"

    assert field_comments(Example) == {"first": "the first", "second": "said above, on two lines", "third": ""}


@pytest.mark.parametrize("module", ["train", "evaluate", "ladder"])
def test_help_names_the_keys_and_no_schema(module):
    done = subprocess.run(
        [sys.executable, "-m", f"uavvlc.{module}", "--help"], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert "docs/keys.md" in done.stdout and "_schema" not in done.stdout
    if module == "train":
        assert "train: paper, quick, smoke, standard" in done.stdout
