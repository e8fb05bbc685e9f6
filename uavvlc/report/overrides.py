"""Hydra override strings as the report reads them: one spelling per value, sweep values expanded."""

from __future__ import annotations

import json
import math
import re


def canon(value) -> str:
    """One spelling per value: numbers as %.12g, booleans true/false, the rest as text."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return format(float(value), ".12g")
    if value is None:
        return "null"
    if not isinstance(value, str):
        return json.dumps(value, sort_keys=True)
    text = value.strip()
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    if text.lower() in ("true", "false"):
        return text.lower()
    if text.lower() in ("null", "none", "~"):
        return "null"
    try:
        return format(float(text), ".12g")
    except ValueError:
        return text


def parse_override(text: str) -> tuple[str, str]:
    """``+key=value`` -> (key, value); a deletion ``~key`` keeps its tilde."""
    text = str(text).strip()
    if text.startswith("~"):
        return text, ""
    key, _, value = text.partition("=")
    return key.lstrip("+"), value


def split_top(text: str) -> list[str]:
    """Split at commas outside brackets and quotes."""
    parts, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def expand_sweep_value(value) -> list[str] | None:
    """The canonical values a Hydra sweep value stands for (None: a form this reader does not expand)."""
    if not isinstance(value, str):
        return [canon(value)]
    text = value.strip()
    call = re.fullmatch(r"(\w+)\((.*)\)", text)
    if call:
        fn, args = call.group(1), split_top(call.group(2))
        if fn == "choice":
            return [canon(a) for a in args]
        if fn == "range":
            try:
                nums = [float(a.split("=")[-1]) for a in args]
            except ValueError:
                return None
            start, stop, step = (0.0, nums[0], 1.0) if len(nums) == 1 else (*nums[:2], nums[2] if len(nums) > 2 else 1)
            if step == 0:
                return None
            count = max(0, math.ceil((stop - start) / step - 1e-9))
            return [canon(start + i * step) for i in range(count)]
        return None
    return [canon(p) for p in split_top(text)]
