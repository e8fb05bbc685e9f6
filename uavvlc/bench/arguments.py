"""The benchmarks' option types: a bad value is an argparse error naming the option and what is
allowed (``python -m uavvlc.bench env: error: argument --batches: 0: allowed an integer >= 1``),
before any work starts."""

from __future__ import annotations

import argparse
import math

from uavvlc.learn.config import device_problem


def integer_at_least(low: int):
    """An argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"{text}: allowed an integer >= {low}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def positive_number(text: str) -> float:
    """An argparse type: a finite number > 0 (seconds)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (0 < value < math.inf):
        raise argparse.ArgumentTypeError(f"{text}: allowed a number > 0")
    return value


def integer_list(text: str) -> list[int]:
    """An argparse type: comma-separated integers >= 1 (``1,2,5``)."""
    parse = integer_at_least(1)
    try:
        return [parse(part) for part in text.split(",")]
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text}: allowed integers >= 1 separated by commas, e.g. 1,2,5") from None


def device(text: str) -> str:
    """An argparse type: a torch device this machine has."""
    problem = device_problem(text)
    if problem:
        raise argparse.ArgumentTypeError(f"{text!r}: {problem}")
    return text
