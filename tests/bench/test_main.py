"""``python -m uavvlc.bench`` (``uavvlc/bench/__main__.py``): every option of every subcommand runs
(tiny timings), and no option is left untried; a missing reference file is one clear error."""

import tempfile

import pytest

from helpers import REFERENCE
from runs import TINY
from uavvlc.bench.__main__ import main, make_parser

FAST_ENV = ["--seconds", "0.01", "--batches", "2", "--sizes", "1,2"]


FAST_TRAIN = ["--seconds", "0.01", "--rounds", "1", "--batch-size", "8", "--updates-per-sample", "1"]


# every invocation the test runs; together they use every option of every subcommand
RUNS = {
    "env-reference": ["env", *FAST_ENV, "--reference", REFERENCE, "--device", "cpu", "--threads", "1"],
    # the crash of issue 16: several slots per decision, the reference timed across frame starts
    "env-slots-10": [
        "env",
        "--slots-per-decision",
        "10",
        "--batches",
        "8",
        "--sizes",
        "3,9",
        "--seconds",
        "0.01",
        "--reference",
        REFERENCE,
    ],  # fmt: skip
    "env-one-decision-per-frame": ["env", *FAST_ENV, "--slots-per-decision", "100", "--reference", REFERENCE],
    "env-no-reference": ["env", *FAST_ENV],
    "train": ["train", *FAST_TRAIN, "--algos", "modified", "ddpg", "--sizes", "quick", "--threads", "1"],
    "window": [
        "window",
        "--envs",
        "2",
        "--horizons",
        "2",
        "--seconds",
        "0.01",
        "--rounds",
        "1",
        "--budget-gib",
        "1",
        "--threads",
        "1",
    ],
    # two tiny seeds batched against two separate runs (each a process of its own)
    "seeds": [
        "seeds",
        "--seeds",
        "2",
        "--train",
        "quick",
        "--seed",
        "5",
        "--parallel",
        "2",
        "--batched-threads",
        "1",
        *(item for override in TINY for item in ("--override", override) if "progress" not in override),
        "--separate-override",
        "train.evaluation_worker=false",
        "--out",
        tempfile.mkdtemp(prefix="uavvlc-test-bench-seeds-"),
    ],
}


def options_used(argv: list[str]) -> set[str]:
    """The destinations of the ``--options`` in ``argv`` (``--slots-per-decision`` -> slots_per_decision)."""
    return {item[2:].replace("-", "_") for item in argv if item.startswith("--")}


def test_every_option_of_every_subcommand_is_run_here():
    parser, subcommands = make_parser()
    for name in subcommands:
        options = set(vars(parser.parse_args([name]))) - {"what"}
        used = set().union(*(options_used(argv) for argv in RUNS.values() if argv[0] == name))
        assert options <= used, f"bench {name}: options not run by this test: {sorted(options - used)}"


SLOW_RUNS = ("seeds",)  # real training processes: about a minute


@pytest.mark.parametrize(
    "name", [pytest.param(name, marks=pytest.mark.slow) if name in SLOW_RUNS else name for name in RUNS]
)
def test_bench_runs(name, capsys):
    main(RUNS[name])
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| ") and not line.startswith("| F |")]
    rows = [row for row in rows if not row.startswith("| algo")]
    assert rows, out
    if "--reference" in RUNS[name]:  # the ratio column is filled
        assert all(not row.rstrip(" |").endswith("-") for row in rows), out
    elif name.startswith("env"):
        assert all(row.rstrip(" |").endswith("-") for row in rows), out


def test_a_missing_reference_file_is_one_clear_error(tmp_path):
    with pytest.raises(SystemExit, match="no such file"):
        main(["env", *FAST_ENV, "--reference", str(tmp_path / "missing.py")])
