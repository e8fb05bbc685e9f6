"""Every config key of a run, its default and what it means, read from the dataclasses' own comments
(the one place each key is defined): ``python -m uavvlc.learn.compose.keys`` prints the reference
that ``docs/keys.md`` holds (a test keeps the two equal), and every entry point's ``--help`` names it.

A key's meaning is its field's trailing comment and the full-line comments just above the field.
"""

from __future__ import annotations

import dataclasses
import inspect
import io
import sys
import textwrap
import tokenize

from omegaconf import MISSING

from uavvlc.config import ScenarioConfig
from uavvlc.learn.config.schema import ControlConfig, DesignConfig, LoggerConfig, RunConfig, TrainConfig


def field_comments(cls: type) -> dict[str, str]:
    """Each field of the dataclass ``cls`` (its own body, not its bases') and its comments."""
    source = textwrap.dedent(inspect.getsource(cls))  # a class body at 4 columns
    names = {f.name for f in dataclasses.fields(cls)}
    comments: dict[str, str] = {}
    above: list[str] = []
    line_start = True
    current: str | None = None
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            text = token.string.lstrip("#").strip()
            if text.startswith("---"):  # a section's heading in the class, not a key's meaning
                text = text.lstrip("- ").split(" ", 1)[-1] if not line_start else ""
                if not text:
                    continue
            if line_start:
                above.append(text)
            elif current is not None:
                comments[current] = " ".join([*above, text]).strip()
                above = []
        elif token.type in (tokenize.NEWLINE, tokenize.NL):
            if current is not None and current not in comments:
                comments[current] = " ".join(above).strip()
                above = []
            line_start, current = True, None
        elif token.type in (tokenize.INDENT, tokenize.DEDENT):
            continue
        else:
            if line_start and token.type == tokenize.NAME and token.string in names and token.start[1] == 4:
                current = token.string
            elif line_start and token.type == tokenize.NAME and token.string in ("def", "class", "@"):
                above = []
            line_start = False
    return comments


def default_of(item: dataclasses.Field) -> str:
    if item.default is not dataclasses.MISSING:
        value = item.default
    elif item.default_factory is not dataclasses.MISSING:
        value = item.default_factory()
    else:
        return "(required)"
    if value is MISSING:
        return "(set by the choice)"
    if dataclasses.is_dataclass(value):
        return "(a group below)"
    return "null" if value is None else repr(value).replace("'", "")


def section(title: str, prefix: str, cls: type, skip: tuple[str, ...] = ()) -> list[str]:
    """One table: every field of ``cls`` (its bases' first) as ``prefix.key``, default, meaning."""
    comments: dict[str, str] = {}
    for base in reversed(cls.__mro__):
        if dataclasses.is_dataclass(base):
            comments |= {k: v for k, v in field_comments(base).items() if v}
    lines = [f"## {title}", "", "| key | default | meaning |", "| --- | --- | --- |"]
    for item in dataclasses.fields(cls):
        if item.name in skip:
            continue
        meaning = comments.get(item.name, "").replace("|", "\\|")
        lines.append(f"| `{prefix}{item.name}` | `{default_of(item)}` | {meaning} |")
    return [*lines, ""]


def reference() -> str:
    """The whole reference (docs/keys.md)."""
    from uavvlc.config import ChannelConfig, SurrogateConfig
    from uavvlc.learn.algorithms import ALGO_CONFIGS

    lines = [
        "# Every config key",
        "",
        "Made by `python -m uavvlc.learn.compose.keys` from the comments of the dataclasses that define",
        "the keys (a test keeps this page equal to its output). Any key is set on the command line,",
        "`python -m uavvlc.train train.lr_actor=3e-4`; the groups' options (`algo=`, `scenario=`,",
        "`train=`, `logger=`) are the files of `conf/`. A family's keys (`algo.*`) apply to the",
        "algorithms of that family (`algo.family`, docs/algorithms.md).",
        "",
    ]
    nested = ("scenario", "algo", "train", "logger", "control", "design")
    lines += section("The run", "", RunConfig, skip=nested)
    lines += section("Scenario (`scenario=`, SPEC 3-7)", "scenario.", ScenarioConfig, skip=("channel", "surrogate"))
    lines += section("The channel", "scenario.channel.", ChannelConfig)
    lines += section("The differentiable path's surrogates", "scenario.surrogate.", SurrogateConfig)
    lines += section("Training (`train=`)", "train.", TrainConfig)
    lines += section("Dashboards (`logger=`)", "logger.", LoggerConfig)
    lines += section("Partial control [D15]", "control.", ControlConfig)
    lines += section("Designs (SPEC 8b)", "design.", DesignConfig)
    for family, config in ALGO_CONFIGS.items():
        lines += section(f"Algorithm family `{family}` (`algo=`)", "algo.", config)
    return "\n".join(lines).rstrip() + "\n"


if __name__ == "__main__":
    sys.stdout.write(reference())
