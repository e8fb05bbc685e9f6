"""The references of a run's final evaluation (heuristic, ceiling, random: [D14], [D17]) from a cache.

They depend on what the run evaluates, not on what it learns: the scenario, the partial control,
the held-out scenarios (``train.final_eval_envs`` from ``train.eval_seed``), the device and torch
threads (the sums' order), and the code. A run with ``train.reference_cache=true`` (the default)
reads them from ``<cache>/references/<key>.json``, the key a hash of all of those (the code as the
hash of every source file of the package, so any change of the code computes them afresh), and
writes them there once computed. ``<cache>`` is ``$UAVVLC_CACHE_DIR``, else ``~/.cache/uavvlc``.
A file is written whole or not at all (a temporary file renamed over it), so jobs of a sweep that
compute the same references at once each leave a whole file of the same numbers.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from dataclasses import asdict
from pathlib import Path

import torch

from uavvlc.learn.config import RunConfig
from uavvlc.policies import REFERENCE_POLICIES

PACKAGE = Path(__file__).resolve().parents[2]  # uavvlc/


def cache_dir() -> Path:
    return Path(os.environ.get("UAVVLC_CACHE_DIR") or Path.home() / ".cache" / "uavvlc") / "references"


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """A hash of every source file of the package (what the references are computed by)."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*.py")):
        digest.update(str(path.relative_to(PACKAGE)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def reference_key(run: RunConfig) -> str:
    """What the references of ``run`` depend on, hashed."""
    hp = run.train
    what = {
        "scenario": asdict(run.scenario),
        "control": asdict(run.control),
        "envs": hp.final_eval_envs,
        "seed": hp.eval_seed,
        "device": hp.device,
        "threads": torch.get_num_threads(),
        "code": code_digest(),
    }
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()[:32]


def cached_references(run: RunConfig) -> dict | None:
    """The references of ``run`` from the cache (None: not there, off, or unreadable)."""
    if not run.train.reference_cache:
        return None
    path = cache_dir() / f"{reference_key(run)}.json"
    try:
        found = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return found if isinstance(found, dict) and set(found) == set(REFERENCE_POLICIES) else None


def store_references(run: RunConfig, references: dict) -> None:
    """Write ``references`` for ``run``'s key (a cache that cannot be written is skipped: it saves time only)."""
    if not run.train.reference_cache or set(references) != set(REFERENCE_POLICIES):
        return
    folder, handle = cache_dir(), None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=folder, suffix=".tmp", delete=False) as handle:
            json.dump(references, handle)
        os.replace(handle.name, folder / f"{reference_key(run)}.json")
    except OSError:
        if handle is not None:
            Path(handle.name).unlink(missing_ok=True)
