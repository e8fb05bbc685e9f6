"""Figures and ``report.md`` of a sweep: ``python -m uavvlc.report <sweep folder>`` (or ``uavvlc-report``).

Reads the job folders of a Hydra multirun sweep (``.hydra/overrides.yaml``, ``config.yaml``,
``metrics.csv``, ``summary.json``, ``checkpoints/final.pt``), groups the jobs into variants (the
overrides without the seed), and writes into the sweep folder one PNG and one PDF per figure and
``report.md``: per experiment of SPEC 10 (E1-E7) tables of the whole-episode evaluations
(steady state first, [D14]) and of training's final window with 95% intervals over seeds, the
heuristic and random references, and for each of the paper's claims present the
measured effect with its interval and a verdict. The exact definitions are written at the top of
the report (``DEFINITIONS``); a number is only ever printed for a variant with successful runs.

Modules: ``experiments`` (one record per experiment of SPEC 10: factors, figure, claims; its
sweep is ``conf/experiment/<name>.yaml``), ``overrides`` (Hydra override strings), ``stats``
(t intervals, effects, verdicts), ``sweep`` (reading job folders into variants), ``formatting``
(numbers as text), ``figures`` (matplotlib), ``markdown`` (report.md and the command line).
"""

from uavvlc.report.experiments import EXPERIMENTS
from uavvlc.report.formatting import fmt, fmt_estimate
from uavvlc.report.markdown import DEFINITIONS, build_report, claims_for, main
from uavvlc.report.overrides import canon, expand_sweep_value
from uavvlc.report.stats import (
    difference,
    mean_ci,
    relative_effect,
    seeds_needed,
    slope_ci,
    spearman,
    t_cdf,
    t_quantile,
    verdict,
)
from uavvlc.report.sweep import final_window_means, read_sweep

__all__ = [
    "DEFINITIONS",
    "EXPERIMENTS",
    "build_report",
    "canon",
    "claims_for",
    "difference",
    "expand_sweep_value",
    "final_window_means",
    "fmt",
    "fmt_estimate",
    "main",
    "mean_ci",
    "read_sweep",
    "relative_effect",
    "seeds_needed",
    "slope_ci",
    "spearman",
    "t_cdf",
    "t_quantile",
    "verdict",
]
