"""The benchmarks' option types (``uavvlc/bench/arguments.py``): a bad value is an argparse error
naming the option and what is allowed, before any work starts."""

import pytest
import torch


@pytest.mark.parametrize(
    "argv,message",
    [
        (["env", "--batches", "0"], "argument --batches: 0: allowed an integer >= 1"),
        (["env", "--seconds", "-1"], "argument --seconds: -1: allowed a number > 0"),
        (
            ["env", "--device", "cuda"],
            "argument --device: 'cuda': allowed cpu: torch.cuda.is_available() is False on this machine",
        ),
        (["env", "--sizes", "0,9"], "argument --sizes: size '0,9': allowed F,M (integers >= 1) such as 3,9"),
        (["train", "--batch-size", "0"], "argument --batch-size: 0: allowed an integer >= 1"),
        (["train", "--rounds", "0"], "argument --rounds: 0: allowed an integer >= 1"),
        (["train", "--threads", "-1"], "argument --threads: -1: allowed an integer >= 1"),
        (["seeds", "--seeds", "0"], "argument --seeds: 0: allowed integers >= 1 separated by commas"),
        (["seeds", "--parallel", "0"], "argument --parallel: 0: allowed an integer >= 1"),
    ],
)
def test_the_benchmarks_bad_options_are_argparse_errors_naming_them(argv, message, monkeypatch, capsys):
    from uavvlc.bench.__main__ import main as bench

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # as on a machine without CUDA
    with pytest.raises(SystemExit) as exited:
        bench(argv)
    assert exited.value.code == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert line.startswith(f"python -m uavvlc.bench {argv[0]}: error: {message}"), line
