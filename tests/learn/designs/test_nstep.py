"""n-step targets (``uavvlc/learn/designs/nstep.py``, ``train.n_step``): the windows' discounted
rewards, their last next state and m, by hand, across batches and an episode end; pending steps
survive a checkpoint."""

import torch
from tensordict import TensorDict

from uavvlc.learn.designs.nstep import AGENT_STEPS, STEPS, NStepReturns

GAMMA = 0.5


def frames(batch: int, length: int, done_at: set[int], start: int = 0) -> TensorDict:
    """A [B, L] batch of 2 agents: reward t + 1 (agent 1: 10x), global reward -(t + 1), next
    observation t + 1, done where t + start is in done_at."""
    t = torch.arange(start, start + length, dtype=torch.float32).expand(batch, length)
    done = torch.tensor([t_ in done_at for t_ in range(start, start + length)]).expand(batch, length).unsqueeze(-1)
    reward = torch.stack([t + 1, 10 * (t + 1)], -1).unsqueeze(-1)  # [B, L, 2, 1]
    return TensorDict(
        {
            ("agents", "observation"): t.view(batch, length, 1, 1).expand(batch, length, 2, 1).clone(),
            ("next", "agents", "observation"): (t + 1).view(batch, length, 1, 1).expand(batch, length, 2, 1).clone(),
            ("next", "agents", "reward"): reward,
            ("next", "global_reward"): -(t + 1).unsqueeze(-1),
            ("next", "done"): done,
        },
        batch_size=[batch, length],
    )


def expected(t: int, n: int, done_at: set[int]) -> tuple[float, int]:
    """(sum of gamma^k (t + k + 1), m) of the window from t, cut after a done."""
    total, m = 0.0, 0
    for k in range(n):
        total += GAMMA**k * (t + k + 1)
        m += 1
        if t + k in done_at:
            break
    return total, m


def test_windows_by_hand_across_batches_and_an_episode_end():
    n, done_at = 3, {4}
    nstep = NStepReturns(n, GAMMA)
    first = nstep(frames(2, 4, done_at))  # steps 0..3: windows of 0 and 1 complete
    second = nstep(frames(2, 4, done_at, start=4))  # steps 4..7: windows of 2..5 complete
    assert first.shape == (2, 2) and second.shape == (2, 4)
    for out, starts in ((first, [0, 1]), (second, [2, 3, 4, 5])):
        for i, t in enumerate(starts):
            total, m = expected(t, n, done_at)
            assert out["agents", "observation"][0, i, 0, 0] == t  # the transition's own state
            assert out["next", "agents", "reward"][0, i, 0, 0] == total
            assert out["next", "agents", "reward"][0, i, 1, 0] == 10 * total
            assert out["next", "global_reward"][0, i, 0] == -total
            assert out[STEPS][0, i, 0] == m and (out[AGENT_STEPS][0, i] == m).all()
            assert out["next", "agents", "observation"][0, i, 0, 0] == t + m  # the window's last next state
    assert second[STEPS][0, :, 0].tolist() == [3, 2, 1, 3]  # 2 and 3 stop at the end of episode 4, 4 at it


def test_pending_steps_survive_a_checkpoint():
    nstep = NStepReturns(3, GAMMA)
    nstep(frames(2, 4, set()))
    again = NStepReturns(3, GAMMA)
    again.load_state_dict(nstep.state_dict())
    torch.testing.assert_close(again(frames(2, 4, set(), start=4)), nstep(frames(2, 4, set(), start=4)))


def test_windows_longer_than_a_batch_wait_for_the_next_batches():
    """n = 5 over batches of 2 steps (train.n_step > scenario.decisions_per_frame, round 4 of issue 41:
    a KeyError on steps_to_next_obs): no window ends in the first two batches, each batch after ends
    two, by hand across them."""
    n, done_at = 5, {6}
    nstep = NStepReturns(n, GAMMA)
    outs = [nstep(frames(2, 2, done_at, start=2 * b)) for b in range(5)]  # steps 0..9
    assert [out.shape[1] for out in outs] == [0, 0, 2, 2, 2]
    assert outs[0][STEPS].shape == (2, 0, 1) and outs[0][AGENT_STEPS].shape == (2, 0, 2, 1)
    for out, starts in zip(outs[2:], ([0, 1], [2, 3], [4, 5]), strict=True):
        for i, t in enumerate(starts):
            total, m = expected(t, n, done_at)
            assert out["next", "agents", "reward"][0, i, 0, 0] == total and out[STEPS][0, i, 0] == m


def test_a_run_whose_n_step_exceeds_a_frames_decisions_trains(tmp_path):
    from runs import compose_run
    from uavvlc.train import train

    summary = train(compose_run("train.n_step=12"), tmp_path)  # 10 decisions a frame
    assert summary["trained"] and summary["updates"] > 0 and summary["final_eval"] is not None
