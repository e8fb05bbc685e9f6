"""Demonstrations as RLPD uses them (Ball et al. 2023) and TD3+BC's normalised weight (Fujimoto and
Gu 2021): ``design.symmetric_sampling`` (half of every batch from the demonstrations' own replay),
``design.critic_layer_norm`` (LayerNorm in the critics), ``design.bc_alpha`` (``alpha / mean|Q|``)."""

import pytest
import torch
from tensordict import TensorDict
from test_algorithms import algorithm_for, collected
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import MLP

from test_train import compose_run
from uavvlc.config import ConfigError
from uavvlc.learn.networks.stacked import StackedMLP
from uavvlc.learn.run.replay import SymmetricReplay
from uavvlc.train import train

DEMOS = ["design.demonstrations=40", "design.demonstration_noise=0"]


def replay(value: float, size: int) -> TensorDictReplayBuffer:
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
    buffer.extend(TensorDict({"source": torch.full((size, 1), value), "row": torch.arange(size)}, [size]))
    return buffer


def test_symmetric_sampling_draws_half_of_every_batch_from_each_replay():
    torch.manual_seed(0)
    learner, demos = replay(0.0, 50), replay(1.0, 7)
    sampled = SymmetricReplay(learner, demos, batch_size=8)
    assert len(sampled) == 50  # when updates may start: the learner's own replay
    sample = sampled.sample(5 * 8)  # a frame's five updates at once
    assert sample.batch_size == (40,) and "index" not in sample.keys()
    for batch in sample.split(8):
        torch.testing.assert_close(batch["source"].squeeze(-1), torch.tensor([0.0] * 4 + [1.0] * 4))
    assert set(sample["row"][sample["source"].squeeze(-1) == 1].tolist()) <= set(range(7))


def loop_for(*overrides):
    from uavvlc.learn.run.loops import make_loop

    algorithm, env, run = algorithm_for(*overrides)
    return make_loop(algorithm, env), algorithm, env


def test_with_symmetric_sampling_the_demonstrations_fill_their_own_replay_only():
    loop, _, _ = loop_for("design.symmetric_sampling=true", *DEMOS)
    loop.collect_demonstrations()
    assert len(loop.replay) == 0 and len(loop.replay.demonstrations) == 40
    assert "demonstration_replay" in loop.required_keys()
    state = loop.seed_state_dict(0)
    fresh, _, _ = loop_for("design.symmetric_sampling=true", *DEMOS)
    fresh.load_state_dict(state)  # a checkpoint holds the demonstrations' replay
    torch.testing.assert_close(fresh.replay.demonstrations.storage[:40], loop.replay.demonstrations.storage[:40])


@pytest.mark.parametrize("algo", ["modified", "masac"])
def test_an_update_reads_half_its_batch_from_the_demonstrations(algo, monkeypatch):
    loop, algorithm, env = loop_for(f"algo={algo}", "design.symmetric_sampling=true", *DEMOS)
    loop.collect_demonstrations()
    seen, sampled = [], loop.replay.sampled[0]
    original = sampled.sample
    monkeypatch.setattr(sampled, "sample", lambda size: seen.append(size) or original(size))
    loop.store(collected(algorithm, env, steps=10))
    _, done = loop.update(2)
    assert done == 2 and seen == [2 * algorithm.hp.batch_size]


def test_stacked_layer_norm_is_torchrls_mlp_with_layer_norm():
    torch.manual_seed(1)
    stacked = StackedMLP(5, 2, [16, 8], members=3, layer_norm=True)
    x = torch.randn(3, 11, 5)
    for g in range(3):
        reference = MLP(
            in_features=5,
            out_features=2,
            num_cells=[16, 8],
            activation_class=nn.ReLU,
            norm_class=nn.LayerNorm,
            norm_kwargs=[
                {"normalized_shape": 16, "elementwise_affine": False},
                {"normalized_shape": 8, "elementwise_affine": False},
            ],
        )
        linears = [m for m in reference if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for linear, (weight, bias) in zip(linears, stacked.layers(), strict=True):
                linear.weight.copy_(weight[g].T)
                linear.bias.copy_(bias[g, 0])
        torch.testing.assert_close(stacked(x)[g], reference(x[g]))
        torch.testing.assert_close(stacked.member(x[g], g), reference(x[g]))


def layer_norms(module: nn.Module) -> set[bool]:
    return {m.layer_norm for m in module.modules() if isinstance(m, StackedMLP)}


CRITICS = {"modified": ("local_critic", "global_critic"), "masac": ("qvalue_network",), "mappo": ("critic_network",)}


@pytest.mark.parametrize("algo", list(CRITICS))
def test_critic_layer_norm_reaches_every_critic_and_no_actor(algo):
    extra = ["algo.rollout_frames=2"] if algo == "mappo" else []
    algorithm, _, _ = algorithm_for(f"algo={algo}", "design.critic_layer_norm=true", *extra)
    for name in CRITICS[algo]:
        assert layer_norms(getattr(algorithm.loss, name)) == {True}, name
    assert layer_norms(algorithm.loss.actor_network) == {False}
    plain, _, _ = algorithm_for(f"algo={algo}", *extra)
    assert all(layer_norms(getattr(plain.loss, name)) == {False} for name in CRITICS[algo])


def test_td3_bc_scales_the_q_term_by_alpha_over_mean_abs_q():
    from uavvlc.learn.designs.demonstrations import DEMONSTRATION_ACTION

    torch.manual_seed(0)
    weighted, env, _ = algorithm_for("design.demonstrations=40", "design.bc_weight=1.0", "design.bc_alpha=2.5")
    with torch.no_grad():
        batch = env.rollout(6, break_when_any_done=False).reshape(-1)
    batch = weighted.process_batch(batch)
    demos = batch[:5].select(("agents", "observation")).clone()
    demos[DEMONSTRATION_ACTION] = torch.rand(5, *batch["agents", "action"].shape[1:]) * 2 - 1
    out = weighted.loss.actor_loss(batch, demos)
    q = out["actor_local_q"] + out["actor_global_q"]  # modified ascends both critics
    scale = 2.5 / q.abs().mean()
    torch.testing.assert_close(out["bc_q_scale"].reshape(()), scale)
    torch.testing.assert_close(out["loss_actor"], -scale * q.mean() + out["loss_bc"])


@pytest.mark.parametrize(
    "overrides,named",
    [
        (["design.symmetric_sampling=true"], "design.symmetric_sampling"),
        (["design.symmetric_sampling=true", *DEMOS, "train.batch_size=31"], "design.symmetric_sampling"),
        (["design.bc_alpha=2.5", *DEMOS], "design.bc_alpha"),
        (["design.bc_alpha=0", *DEMOS, "design.bc_weight=1.0"], "design.bc_alpha"),
        (["algo=mappo", "design.critic_layer_norm=true", "design.symmetric_sampling=true", *DEMOS], "design."),
    ],
)
def test_rlpd_settings_out_of_range_are_refused_naming_the_key(tmp_path, overrides, named):
    with pytest.raises(ConfigError, match=f"{named}.*=.*allowed"):
        train(compose_run(*overrides), tmp_path)
