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
def test_help_names_the_keys_and_no_schema(module, capsys):
    """``python -m uavvlc.<module> --help`` (Hydra's entry points in a process of their own: their help
    reconfigures logging; the ladder's in this one)."""
    if module == "ladder":
        from uavvlc.ladder import main

        assert main(["--help"]) == 0
        out = capsys.readouterr().out
    else:
        command = [sys.executable, "-m", f"uavvlc.{module}", "--help"]
        done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=120)
        assert done.returncode == 0, done.stderr
        out = done.stdout
    assert "docs/keys.md" in out and "_schema" not in out
    if module == "train":
        assert "train: paper, quick, smoke, standard" in out
