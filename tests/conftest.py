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
