"""The algorithm seam at run time: a minimal family that implements only what ``Algorithm`` declares
(its five hooks) trains end to end through ``Experiment``, off- and on-policy, one seed and a batch
of seeds, and the loop touches nothing of it that the seam does not declare.

``tests/test_architecture.py`` sees the imports; this sees the calls. Every attribute the loop
(anything outside the family's own code) reads of the algorithm is recorded and checked against
the seam's declaration (``Algorithm``'s public methods and annotated attributes); a loop that calls
an undeclared hook fails here, as the last two tests show by planting one.
"""

import sys
from dataclasses import dataclass, replace

import pytest
import torch
from tensordict import TensorDict

from runs import compose_run
from uavvlc.learn.algorithms import Algorithm, UpdateStage
from uavvlc.learn.compose import to_run_config
from uavvlc.learn.config import AlgoConfig, OnPolicyConfig
from uavvlc.learn.networks.ddpg import ACTION, OBS, make_actor
from uavvlc.learn.networks.stacked import MultiAgentStackedMLP, seed_means
from uavvlc.learn.run.experiment import Experiment
from uavvlc.learn.seeds.folders import seed_runs

DECLARED = {name for name in dir(Algorithm) if not name.startswith("_")} | set(Algorithm.__annotations__)


class ToyLoss(torch.nn.Module):
    """A per-agent value ``V_f(o_f)`` regressed on the agents' reward, and an actor pulled toward
    zero action: the least a loss can be, with its means per seed (batches ``[S, n]``)."""

    def __init__(self, actor, env, seeds: int):
        super().__init__()
        n_agents, obs_dim = env.full_observation_spec_unbatched[OBS].shape[-2:]
        self.actor_network, self.seeds = actor, seeds
        self.value = MultiAgentStackedMLP(
            obs_dim, 1, n_agents, centralized=False, share_params=False, num_cells=[8], seeds=seeds
        )
        self.in_keys = [OBS, ("next", "agents", "reward")]

    def forward(self, batch):
        batch = batch if batch.batch_dims == 2 else batch.unsqueeze(0)
        value = self.value(batch.get(OBS))
        critic = (value - batch.get(("next", "agents", "reward"))).pow(2)
        actor = self.actor_network(batch.select(OBS).clone()).get(ACTION).pow(2).sum(-1)
        out = {"loss_value": seed_means(critic, self.seeds), "loss_actor": seed_means(actor, self.seeds)}
        return TensorDict(out, batch_size=[])


class RecordedFamily(Algorithm):
    """Only the five hooks; every attribute read from outside this module is recorded."""

    reads: list[tuple[str, str]] = []

    def __getattribute__(self, name):
        frame = sys._getframe(1)
        if frame.f_locals.get("self") is not self:  # a read from outside the family's own methods
            RecordedFamily.reads.append((name, frame.f_globals.get("__name__", "")))
        return super().__getattribute__(name)

    @classmethod
    def make_actor(cls, run, env, seeds: int = 1):
        return make_actor(env, [8], joint=False, seeds=seeds)

    def make_loss(self, actor, seeds, streams):
        return ToyLoss(actor, self.env, seeds)

    def update_stages(self):
        groups = [{"params": list(self.loss.parameters()), "lr": 1e-3}]
        return [UpdateStage("toy", self.loss, ("loss_value", "loss_actor"), groups, policy_terms=("loss_actor",))]

    def collection_policy(self):
        return self.actor

    def toy_helper(self):  # not part of the seam: the loop must not call it
        return None


@dataclass
class ToyConfig(AlgoConfig):
    family: str = "toy"

    @classmethod
    def associated_class(cls):
        return RecordedFamily

    @classmethod
    def batches_seeds(cls) -> bool:
        return True


@dataclass
class ToyOnPolicyConfig(OnPolicyConfig):
    family: str = "toy_on_policy"

    @classmethod
    def associated_class(cls):
        return RecordedFamily

    @classmethod
    def batches_seeds(cls) -> bool:
        return True


def toy_run(config, *overrides):
    run = to_run_config(compose_run("train.evaluation_worker=false", *overrides))
    algo = (
        config(name="toy", rollout_frames=2, epochs=2, minibatch_size=20)
        if config is ToyOnPolicyConfig
        else config(name="toy")
    )
    return replace(run, algo=algo)


def fit(run, folder, seeds: int):
    RecordedFamily.reads = []
    if seeds == 1:
        return Experiment(run, folder).fit()
    runs = seed_runs(replace(run, train=replace(run.train, seeds=seeds)))
    folders = [folder / f"seed{r.seed}" for r in runs]
    for own in folders:
        own.mkdir(parents=True)
    return Experiment.of_seeds(runs, folders).fit()


@pytest.mark.parametrize("config", [ToyConfig, ToyOnPolicyConfig], ids=["off_policy", "on_policy"])
@pytest.mark.parametrize("seeds", [1, 2], ids=["single", "batched"])
def test_a_family_of_the_five_hooks_trains_through_the_loop_and_is_read_through_the_seam_only(tmp_path, config, seeds):
    summary = fit(toy_run(config), tmp_path, seeds)
    runs = summary["runs"] if seeds > 1 else [summary]
    assert all(run["updates"] > 0 and run["final_eval"] is not None for run in runs)
    read = {name for name, _ in RecordedFamily.reads}
    assert read <= DECLARED, sorted(read - DECLARED)
    assert {"update_stages", "collection_policy", "seed_state_dict", "streams", "actor"} <= read


def test_a_loop_that_calls_an_undeclared_hook_fails_here(tmp_path, monkeypatch):
    from uavvlc.learn.run.off_policy import OffPolicyLoop

    original = OffPolicyLoop.store

    def store_and_call_a_helper(self, data):
        self.algorithm.toy_helper()  # exists on this family, declared by no seam
        return original(self, data)

    monkeypatch.setattr(OffPolicyLoop, "store", store_and_call_a_helper)
    fit(toy_run(ToyConfig), tmp_path, 1)
    read = {name for name, _ in RecordedFamily.reads}
    assert "toy_helper" in read - DECLARED


def test_a_loop_that_calls_what_only_one_family_has_fails_with_the_minimal_family(tmp_path, monkeypatch):
    from uavvlc.learn.run.off_policy import OffPolicyLoop

    original = OffPolicyLoop.store

    def store_and_read_the_noise(self, data):
        self.algorithm.noise.step()  # the paper's family's exploration, not the seam's
        return original(self, data)

    monkeypatch.setattr(OffPolicyLoop, "store", store_and_read_the_noise)
    with pytest.raises(AttributeError, match="noise"):
        fit(toy_run(ToyConfig), tmp_path, 1)
