"""The update (``uavvlc/learn/run/update.py``): for any family and any number of seeds, and the residual
design's safeguards in it (critic burn-in, an action penalty on the policy's step).

Seeds as a batch dimension (``train.seeds``): a batched algorithm's updates change nothing but the
speed. Seed k of a batched algorithm, built from the weights seed k's single run builds and fed the
same batches and the same random draws (its stream in the state of that run's generator), ends with
exactly that run's weights, optimizer state and logged losses: bit for bit for the paper's family;
for SAC and PPO to float rounding (their stacked actor's last bias gradient, a reduction over the
batch, can round a seed's block one ulp apart from a run of its own; tested to a tolerance of about
a thousand float32 ulps after six updates, where a wrong seed's data, stream, temperature, clip
or mean is off by orders of magnitude more)."""

import pytest
import torch
from hydra import compose, initialize_config_dir

from helpers import transitions
from runs import algorithm_env, collected, loop_algorithm_env
from uavvlc.learn.algorithms import make_algorithm
from uavvlc.learn.compose import register_configs, to_run_config
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.run.update import Updater
from uavvlc.policies import ACTION

register_configs()


SMALL = [
    "train.actor_hidden=[16]",
    "train.local_critic_hidden=[16]",
    "train.global_critic_hidden=[16]",
    "train.batch_size=16",
    "scenario.num_uavs=2",
    "scenario.num_users=4",
]


PPO = ["algo.minibatch_size=16"]


CASES = {
    "modified": ["algo=modified"],
    "maddpg": ["algo=maddpg"],
    "dec_maddpg": ["algo=dec_maddpg"],
    "ddpg": ["algo=ddpg"],
    "twin_local": ["algo=modified", "algo.twin_local_critic=true"],
    "heuristic_allocation": ["algo=modified", "control.allocation=heuristic"],
    "masac": ["algo=masac"],
    "isac_heuristic_motion": ["algo=isac", "control.motion=heuristic", "design.critic_burn_in=2"],
    "masac_penalty_alpha": ["algo=masac", "design.action_penalty=0.5", "algo.alpha_init=0.3"],
    "mappo": ["algo=mappo", *PPO],
    "ippo_normalized": ["algo=ippo", "algo.normalize_advantage=true", *PPO],
}


EXACT = ("modified", "maddpg", "dec_maddpg", "ddpg", "twin_local", "heuristic_allocation")


SEEDS, UPDATES, NOISE_SEEDS = (5, 9), 6, (101, 202)


def run_config(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return to_run_config(compose(config_name="config", overrides=[*SMALL, *overrides]))


def single_algorithm(run, seed):
    """Seed ``seed``'s algorithm as its single run builds it (torch's generator seeded with its seed)."""
    torch.manual_seed(seed)
    return make_algorithm(run, make_env(run, 4, seed=0), anneal_frames=10, seeds=[seed])


def seed_batches(run, algorithm, seed):
    """``UPDATES`` batches of one seed's transitions (its own env stream, its policy's samples and,
    on-policy, their GAE), drawn by fixed indices."""
    env = make_env(run, 4, seed=seed)
    if run.algo.on_policy():
        with torch.no_grad():
            data = env.rollout(12, policy=algorithm.collection_policy(), break_when_any_done=False)
        data = algorithm.process_batch(AgentDone.from_env(env)(data)).reshape(-1)
    else:
        data = transitions(env, 12)
    index = torch.randint(len(data), (UPDATES, run.train.batch_size), generator=torch.Generator().manual_seed(seed))
    return [data[i] for i in index]


def assert_states(got: dict, expected: dict, exact: bool, name: str) -> None:
    assert got.keys() == expected.keys(), name
    for key, value in expected.items():
        assert got[key].shape == value.shape, (name, key)
        if exact:
            assert torch.equal(got[key], value), (name, key)
        else:
            torch.testing.assert_close(got[key], value, rtol=1e-4, atol=1e-4, msg=f"{name} {key}")


@pytest.mark.parametrize("case", list(CASES))
def test_seed_k_of_a_batched_algorithm_follows_its_single_run(case):
    run = run_config(*CASES[case])
    singles = [single_algorithm(run, seed) for seed in SEEDS]
    batched = make_algorithm(run, make_env(run, 4 * len(SEEDS), seed=list(SEEDS)), 10, list(SEEDS))
    batches = [seed_batches(run, single, seed) for single, seed in zip(singles, SEEDS, strict=True)]
    single_updaters = [Updater.of(single, "cpu") for single in singles]
    single_terms = []
    for noise, single, updater, own in zip(NOISE_SEEDS, singles, single_updaters, batches, strict=True):
        torch.manual_seed(noise)  # a single run draws from torch's global stream
        single_terms.append([single.summarize(updater.step(batch))[0] for batch in own])
    for k, noise in enumerate(NOISE_SEEDS):
        batched.device_streams.generators[k].manual_seed(noise)  # seed k's stream in that state
    updater = Updater.of(batched, "cpu")
    batched_terms = [batched.summarize(updater.step(torch.stack(pair))) for pair in zip(*batches, strict=True)]
    exact = case in EXACT
    for k, (single, single_updater) in enumerate(zip(singles, single_updaters, strict=True)):
        ours = [terms[k] for terms in batched_terms]
        if exact:
            assert ours == single_terms[k]
        else:
            assert [list(t) for t in ours] == [list(t) for t in single_terms[k]]
            for mine, theirs in zip(ours, single_terms[k], strict=True):
                assert mine == pytest.approx(theirs, rel=1e-4, abs=1e-4)
        assert_states(batched.seed_state_dict(k)["loss"], single.loss.state_dict(), exact, "loss")
        optimizers, expected = updater.seed_state_dict(k), single_updater.state_dict()
        assert optimizers["updates"] == expected["updates"] == UPDATES
        assert optimizers["policy_updates"] == expected["policy_updates"]
        for name in expected.keys() - {"updates", "policy_updates"}:
            assert optimizers[name]["param_groups"] == expected[name]["param_groups"], name
            for index, state in expected[name]["state"].items():
                assert_states(optimizers[name]["state"][index], state, exact, f"{name}[{index}]")


@pytest.mark.parametrize("case", ["masac", "mappo"])
def test_a_batched_seed_is_not_its_neighbours(case):
    """The check above can fail: seed 1's batched weights are not seed 0's single run's."""
    run = run_config(*CASES[case])
    single = single_algorithm(run, SEEDS[0])
    batched = make_algorithm(run, make_env(run, 4 * len(SEEDS), seed=list(SEEDS)), 10, list(SEEDS))
    state = batched.seed_state_dict(1)["loss"]
    assert any(not torch.allclose(state[key], value) for key, value in single.loss.state_dict().items())


def weights(module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def changed(before, module) -> bool:
    return any(not torch.equal(a, b) for a, b in zip(before, module.parameters(), strict=True))


def test_ddpg_trains_its_critics_alone_for_the_burn_in_then_its_actors():
    loop, algorithm, env = loop_algorithm_env("algo=dec_maddpg", "design.critic_burn_in=3")
    loop.store(collected(algorithm, env))
    loss = algorithm.loss
    actor, critic, target = (
        weights(loss.nets["actor"]),
        weights(loss.nets["local_critic"]),
        weights(loss.target_nets["local_critic"]),
    )
    loop.update(3)
    assert not changed(actor, loss.nets["actor"])  # frozen
    assert changed(critic, loss.nets["local_critic"]) and changed(target, loss.target_nets["local_critic"])
    loop.update(1)
    assert changed(actor, loss.nets["actor"])


def test_sac_trains_its_critics_alone_for_the_burn_in_then_its_actor_and_temperature():
    loop, algorithm, env = loop_algorithm_env("algo=isac", "design.critic_burn_in=3", "design.action_penalty=0.5")
    loop.store(collected(algorithm, env))
    loss = algorithm.loss
    actor, alpha, critic = weights(loss.actor_network), loss.log_alpha.detach().clone(), weights(loss.qvalue_network)
    out, _ = loop.update(3)
    assert not changed(actor, loss.actor_network) and torch.equal(loss.log_alpha.detach(), alpha)  # the penalty too
    assert changed(critic, loss.qvalue_network) and "loss_action" not in out.keys()
    loop.update(1)
    assert changed(actor, loss.actor_network)


@pytest.mark.parametrize("algo", ["dec_maddpg", "isac", "ippo"])
def test_the_loop_adds_lambda_times_the_mean_squared_deterministic_action_to_the_policys_step(algo, monkeypatch):
    """Every family's policy step sums its own terms and ``lambda mean ||a||^2`` of the actor's
    deterministic action (residual learning's safeguard, the loop's, not the family's)."""
    from uavvlc.learn.run.update import StageOptimizer, Updater

    extra = ["algo.rollout_frames=2", "algo.minibatch_size=20"] if algo == "ippo" else []
    delay = ["algo.policy_delay=1"] if algo == "dec_maddpg" else []
    algorithm, env = algorithm_env(f"algo={algo}", "design.action_penalty=0.5", *extra, *delay)
    data = collected(algorithm, env)
    batch = algorithm.process_batch(data).reshape(-1)  # GAE for ippo
    expected = 0.5 * deterministic_actions_on(algorithm, batch).pow(2).sum(-1).mean()
    totals, original = [], StageOptimizer.step
    monkeypatch.setattr(
        StageOptimizer, "step", lambda self, total: totals.append(total.detach()) or original(self, total)
    )
    updater = Updater.of(algorithm, "cpu")
    out = updater.update(batch.clone())
    policy_stage = [stage for stage in updater.stages if stage.policy_terms][-1]
    terms = out[policy_stage.name]
    torch.testing.assert_close(terms["loss_action"], expected)
    own = sum(terms[name] for name in policy_stage.terms)
    torch.testing.assert_close(totals[-1], own + expected)


def deterministic_actions_on(algorithm, batch) -> torch.Tensor:
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return algorithm.actor(batch.select(("agents", "observation")).clone()).get(ACTION)


@pytest.mark.parametrize("algo", ["algo=modified", "algo=matd3", "algo=isac"], ids=["ddpg", "td3", "sac"])
def test_policy_updates_count_the_updates_that_stepped_the_policy(algo):
    """With a burn-in of 3 and a policy delay d (2 for modified and matd3, 1 for SAC), the policy is
    first stepped at update d * ceil(4 / d): 4 for every family here; then every d-th."""
    loop, algorithm, env = loop_algorithm_env(algo, "design.critic_burn_in=3")
    loop.store(collected(algorithm, env))
    loop.update(3)
    assert (loop.updates, loop.policy_updates) == (3, 0)
    loop.update(1)
    assert (loop.updates, loop.policy_updates) == (4, 1)
    loop.update(4)
    every = algorithm.run.algo.policy_every()
    assert loop.policy_updates == 1 + 4 // every
    state = loop.updater.state_dict()
    assert state["policy_updates"] == loop.policy_updates
    loop.updater.load_state_dict({**state, "policy_updates": 0})
    assert loop.policy_updates == 0


def test_a_burn_in_whose_policy_delay_leaves_no_policy_step_is_refused_at_start():
    """Issue 41's case: 25 updates, a burn-in of 24 and a policy delay of 2: the actor would first step at update 26."""
    from uavvlc.config import ConfigError
    from uavvlc.learn.compose import to_run_config

    def composed(burn_in):
        tiny = ["train.total_decisions=160", "train.init_random_decisions=40", "train.num_envs=2"]
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            cfg = compose(
                config_name="config", overrides=["algo=modified_team", f"design.critic_burn_in={burn_in}", *tiny]
            )
        return to_run_config(cfg)

    with pytest.raises(ConfigError, match="design.critic_burn_in=24: allowed small enough .* stepped at update 26"):
        composed(24)
    assert composed(23).design.critic_burn_in == 23  # stepped at update 24 of 25
