import pytest
import torch

# The tests work on small tensors: one thread avoids OpenMP/MKL wake-up stalls when the two cores
# are shared with other work (the suite's own subprocesses, a parallel collector).
torch.set_num_threads(1)


@pytest.fixture(scope="session")
def stopped(tmp_path_factory):
    """One run stopped after 4 of its 8 frames: its last.pt (shared by the test files of resumes
    and checkpoints that cannot be used: tests copy what they change)."""
    from runs import stopped_run

    return stopped_run(tmp_path_factory.mktemp("stopped") / "run")


@pytest.fixture(autouse=True)
def own_reference_cache(tmp_path_factory, monkeypatch):
    """Each test its own, empty cache of references (uavvlc/learn/evaluation/reference_cache.py): a
    test that changes the code's behaviour (a planted bug, a monkeypatch) never reads another's."""
    monkeypatch.setenv("UAVVLC_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))


def _absl_handler_on_the_real_stderr() -> None:
    """absl (imported by rliable, the report's aggregate) makes its logging handler at import on the
    sys.stderr of the moment: under pytest, the capture's stream, which absl's handler then closes
    when Hydra (an in-process run) reconfigures logging, and pytest's capture with it. Pointed at
    the process's own stderr (which absl never closes), as it is outside pytest."""
    import sys

    from absl import logging as absl_logging

    absl_logging.get_absl_handler().python_handler.stream = sys.__stderr__


_absl_handler_on_the_real_stderr()


@pytest.fixture(autouse=True)
def fewer_bootstrap_draws(monkeypatch):
    """rliable's bootstrap (the report's aggregate) with 200 draws, not the report's 2,000: what the
    tests assert of it (the IQM, a probability of 0 or 1, the layout) does not depend on their number."""
    from uavvlc.report import aggregate

    monkeypatch.setattr(aggregate, "BOOTSTRAP_REPS", 200)
