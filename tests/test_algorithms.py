"""The SAC and PPO families on TorchRL's losses: end to end (presets, partial control, designs,
resume), their refusals, and the wiring of each checked against what its loss must compute, so
that a planted wiring bug fails here:

- SAC: the critics' target is the agents' own reward plus the discounted soft value of the next
  state (a wrong reward key, the critic fed the agents' part instead of the executed action, a
  wrong discount fail); the target critics move by ``tau`` toward the online ones at every update
  (no target update fails); the collector samples from the trained actor.
- PPO: GAE equals a scalar reference of the advantages (a sign, a reward or done key, the lambda
  fail); at a round's first minibatch the clipped objective is minus the mean advantage (the
  stored log-probabilities are the collecting policy's: a stale collection policy, a wrong
  log-prob key fail); the collector samples from the trained actor.
"""

import pytest
import torch
from hydra import compose, initialize_config_dir

from test_train import TINY, compose_run, rows
from uavvlc.config import ConfigError
from uavvlc.learn.algorithms import make_algorithm
from uavvlc.learn.compose import to_run_config
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.designs.agent_done import AgentDone
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.networks.probabilistic import ACTION_LOG_PROB, STATE_VALUE
from uavvlc.learn.records import checkpoint
from uavvlc.learn.run.loops import make_loop
from uavvlc.train import train

# PPO within TINY's 8 frames: a round every 2 frames (4 scenarios x 10 decisions x 2 = 80 decisions)
PPO_TINY = ["algo.rollout_frames=2", "algo.minibatch_size=40", "algo.epochs=2"]
NEW = {"masac": [], "isac": [], "mappo": PPO_TINY, "ippo": PPO_TINY}
ADVANTAGE, VALUE_TARGET = ("agents", "advantage"), ("agents", "value_target")


def algorithm_for(*overrides, batch: int = 4):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        run = to_run_config(compose(config_name="config", overrides=[*TINY, *overrides]))
    env = make_env(run, batch, seed=0)
    return make_algorithm(run, env, anneal_frames=1), env, run


def loop_for(*overrides):
    """An algorithm and the training loop that trains it (its data and updates)."""
    algorithm, env, run = algorithm_for(*overrides)
    return make_loop(algorithm, env), algorithm, env, run


def collected(algorithm, env, steps: int = 5):
    """``[B, steps]`` transitions collected by the algorithm's collection policy, per-agent dones added."""
    with torch.no_grad():
        data = env.rollout(steps, policy=algorithm.collection_policy(), break_when_any_done=False)
    return AgentDone.from_env(env)(data)


def ends_beside_the_references(summary: dict, folder, loss_column: str) -> None:
    """A run that trained, its final evaluation beside the heuristic's, the ceiling's and random's."""
    assert summary["updates"] > 0 and (folder / "checkpoints" / "final.pt").is_file()
    for name in ("final_eval", "heuristic_policy_eval", "ceiling_policy_eval", "random_policy_eval"):
        assert -3.0 < summary[name]["steady_reward"] < 1.0, name
    assert loss_column in (folder / "metrics.csv").read_text().splitlines()[0].split(",")


LOSS_COLUMN = {"sac": "train/loss_qvalue", "ppo": "train/loss_objective"}


@pytest.mark.parametrize(
    "algo,extra",
    [
        ("masac", ["control.allocation=heuristic", "train.n_step=3"]),
        ("isac", ["control.motion=heuristic", "design.relative_features=true"]),
        ("mappo", [*PPO_TINY, "control.allocation=heuristic", "design.waypoint=users"]),
        ("ippo", [*PPO_TINY, "scenario=L1"]),
    ],
    ids=["masac-allocation-nstep", "isac-motion-relative", "mappo-allocation-waypoint", "ippo-L1"],
)
def test_the_new_algorithms_end_to_end_under_partial_control_and_designs(tmp_path, algo, extra):
    summary = train(compose_run(f"algo={algo}", *extra), tmp_path)
    ends_beside_the_references(summary, tmp_path, LOSS_COLUMN["sac" if "sac" in algo else "ppo"])


@pytest.mark.parametrize("algo", ["masac", "mappo"])
def test_a_resumed_run_ends_with_the_numbers_of_an_uninterrupted_one(tmp_path, algo):
    extra = [f"algo={algo}", *NEW[algo], "train.checkpoint_every_decisions=120"]
    full = train(compose_run(*extra), tmp_path / "full")
    ends_beside_the_references(full, tmp_path / "full", LOSS_COLUMN["sac" if "sac" in algo else "ppo"])
    train(compose_run(*extra), tmp_path / "part", stop_after_frames=3)  # mid-rollout for mappo
    last = tmp_path / "part" / "checkpoints" / "last.pt"
    resumed = train(compose_run(f"resume={last}", *extra), tmp_path / "resumed")
    assert rows(tmp_path / "resumed") == rows(tmp_path / "full")
    assert resumed["final_eval"] == full["final_eval"]
    loaded = [checkpoint.load(tmp_path / d / "checkpoints" / "final.pt")["loss"] for d in ("full", "resumed")]
    assert all(torch.equal(loaded[0][key], loaded[1][key]) for key in loaded[0])


@pytest.mark.parametrize(
    "overrides,named",
    [
        (["algo=masac", "design.demonstrations=10", "design.bc_weight=1.0"], "design.bc_weight"),
        (["algo=isac", "train.actor_saturation_penalty=0.1"], "train.actor_saturation_penalty"),
        (["algo=mappo", "train.n_step=3"], "train.n_step"),
        (["algo=ippo", "design.demonstrations=10"], "design.demonstrations"),
        (["algo=mappo", "algo.rollout_frames=9"], "algo.rollout_frames"),
        (["algo=masac", "algo.family=ppo"], "algo.family"),
        (["algo=mappo", "algo.lmbda=1.5"], "algo.lmbda"),
    ],
)
def test_what_a_family_does_not_do_is_refused_naming_the_key(tmp_path, overrides, named):
    with pytest.raises(ConfigError, match=f"{named}=.*allowed"):
        train(compose_run(*overrides), tmp_path)
    assert not (tmp_path / "metrics.csv").exists()


# -- SAC's wiring ----------------------------------------------------------------------------------
def q_values(loss, batch) -> torch.Tensor:
    """Every online critic's ``Q_k`` ``[K, n, F]`` on ``batch`` (its stored action, as executed)."""
    action = loss.executed(batch, batch.get(("agents", "action")))
    return loss.qvalue_network(batch.get(("agents", "observation")), action).squeeze(-1)


@pytest.mark.parametrize("control", ["agents", "heuristic"], ids=["full", "heuristic-allocation"])
def test_sac_regresses_each_critic_on_the_agents_own_reward(control):
    """gamma = 0: every critic's target is ``r_f`` exactly, whatever the next state's sample."""
    algorithm, env, _ = algorithm_for("algo=masac", "train.gamma=0", f"control.allocation={control}")
    batch = collected(algorithm, env).reshape(-1)
    expected = (q_values(algorithm.loss, batch) - batch.get(("next", "agents", "reward")).squeeze(-1)).pow(2)
    out = algorithm.loss(batch.clone())
    torch.testing.assert_close(out["loss_qvalue"], expected.sum(0).mean().reshape(1))
    if control == "heuristic":  # the critic sees the executed action: the heuristic's part changes Q
        moved = batch.clone()
        moved.set(("agents", "heuristic_action"), -moved.get(("agents", "heuristic_action")))
        assert not torch.allclose(q_values(algorithm.loss, moved), q_values(algorithm.loss, batch))


def test_sac_bootstraps_from_the_next_state_discounted_unless_terminated():
    """With gamma > 0 the target moves with the next state's value; a terminated transition
    bootstraps nothing (the target is r_f)."""
    algorithm, env, _ = algorithm_for("algo=isac", "train.gamma=0.9")
    batch = collected(algorithm, env).reshape(-1)
    terminated = batch.clone()
    terminated.set(("next", "agents", "terminated"), torch.ones_like(batch.get(("next", "agents", "terminated"))))
    terminated.set(("next", "agents", "done"), torch.ones_like(batch.get(("next", "agents", "done"))))
    reward = batch.get(("next", "agents", "reward")).squeeze(-1)
    expected = (q_values(algorithm.loss, batch) - reward).pow(2).sum(0).mean()
    torch.testing.assert_close(algorithm.loss(terminated)["loss_qvalue"], expected.reshape(1))
    torch.manual_seed(0)
    live = algorithm.loss(batch.clone())["loss_qvalue"]
    assert not torch.isclose(live, expected)


def test_sac_moves_its_target_critics_by_tau_at_every_update():
    loop, algorithm, env, run = loop_for("algo=masac", "train.tau=0.25")
    loop.store(collected(algorithm, env))
    loss = algorithm.loss
    before = [p.clone() for p in loss.target_qvalue_network.parameters()]
    loop.update(1)
    pairs = zip(before, loss.target_qvalue_network.parameters(), loss.qvalue_network.parameters(), strict=True)
    for old, after, online in pairs:
        torch.testing.assert_close(after, 0.75 * old + 0.25 * online.detach())
    assert any(not torch.equal(a, b) for a, b in zip(before, loss.target_qvalue_network.parameters(), strict=True))
    assert loop.updates == 1


@pytest.mark.parametrize("algo", ["masac", "mappo"])
def test_the_collector_samples_from_the_trained_actor(algo):
    """The collection policy, taken once (as the loop's collector takes it), follows the actor's
    updates: after an update its distribution is the updated actor's."""
    loop, algorithm, env, _ = loop_for(f"algo={algo}", *NEW[algo])
    policy = algorithm.collection_policy()
    td = env.reset()
    with torch.no_grad():
        before = policy(td.clone()).get(("agents", "loc"))
    for frame in collected(algorithm, env, steps=20).split(10, dim=1):
        loop.store(frame)
    loop.update(1 if algo == "masac" else loop.due_updates(None, 0))
    with torch.no_grad():
        collecting = policy(td.clone()).get(("agents", "loc"))
        trained = algorithm.actor(td.clone()).get(("agents", "loc"))
    assert not torch.equal(collecting, before)
    torch.testing.assert_close(collecting, trained)


# -- PPO's wiring ----------------------------------------------------------------------------------
def reference_gae(reward, value, next_value, done, terminated, gamma, lmbda):
    """Plain loops over ``[B, T, F]``: delta_t = r_t + gamma (1 - term_t) V(s_t+1) - V(s_t);
    A_t = delta_t + gamma lmbda (1 - done_t) A_t+1."""
    batch, steps, agents = reward.shape
    advantage = torch.zeros(batch, steps, agents, dtype=torch.float64)
    for b in range(batch):
        for f in range(agents):
            running = 0.0
            for t in reversed(range(steps)):
                delta = reward[b, t, f] + gamma * (1 - terminated[b, t, f]) * next_value[b, t, f] - value[b, t, f]
                running = delta + gamma * lmbda * (1 - done[b, t, f]) * running
                advantage[b, t, f] = running
    return advantage


def test_ppo_advantages_are_gae_of_the_agents_own_rewards():
    algorithm, env, run = algorithm_for("algo=ippo", *PPO_TINY, "train.gamma=0.9", "algo.lmbda=0.8")
    data = collected(algorithm, env, steps=12)
    done = data.get(("next", "agents", "done")).clone()
    done[:, 5] = True  # an episode's end inside the rollout
    data.set(("next", "agents", "done"), done)
    loss = algorithm.loss
    with torch.no_grad():
        algorithm.process_batch(data)  # the round's GAE
        critic = loss.critic_network
        value = critic(data.clone()).get(STATE_VALUE).squeeze(-1).double()
        next_value = critic(data.get("next").clone()).get(STATE_VALUE).squeeze(-1).double()
    squeeze = [data.get(("next", "agents", k)).squeeze(-1).double() for k in ("reward", "done", "terminated")]
    expected = reference_gae(squeeze[0], value, next_value, squeeze[1], squeeze[2], 0.9, 0.8)
    torch.testing.assert_close(data.get(ADVANTAGE).squeeze(-1).double(), expected, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(data.get(VALUE_TARGET).squeeze(-1).double(), expected + value, rtol=1e-5, atol=1e-5)


def test_ppo_objective_at_a_rounds_start_is_minus_the_mean_advantage():
    """Collected by the policy being trained, every importance ratio is 1 before the first step."""
    algorithm, env, _ = algorithm_for("algo=mappo", *PPO_TINY, "algo.entropy_coef=0")
    data = collected(algorithm, env, steps=6)
    loss = algorithm.loss
    algorithm.process_batch(data)
    batch = data.reshape(-1)
    out = loss(batch.clone())
    torch.testing.assert_close(out["loss_objective"], -batch.get(ADVANTAGE).mean().reshape(1), rtol=1e-5, atol=1e-6)
    assert ACTION_LOG_PROB in batch.keys(True, True)


def test_ppo_uses_each_rollout_once_and_collects_none_at_random():
    loop, algorithm, env, run = loop_for("algo=mappo", *PPO_TINY)
    assert loop.random_decisions == 0 and algorithm.algo.on_policy()
    frame = collected(algorithm, env, steps=run.scenario.decisions_per_frame)
    loop.store(frame)
    assert loop.due_updates(None, 0) is None  # half a rollout
    loop.store(frame)
    due = loop.due_updates(None, 0)
    assert due == 2 * 2  # epochs x (80 decisions / 40)
    _, done = loop.update(due)
    assert done == due == loop.updates and loop.rollout == []


def test_seeds_of_an_algorithm_not_batched_run_one_after_another_as_single_runs(tmp_path):
    """``train.seeds=2`` of matd3 (TorchRL's TD3Loss draws from torch's one generator: it does not
    batch): two seed folders (as a batched run writes), seed 1's numbers its single run's."""
    short = ["train.total_decisions=160", "train.eval_every_decisions=80"]  # 4 frames
    summary = train(compose_run("algo=matd3", "seed=0", "train.seeds=2", *short), tmp_path / "seq")
    assert summary["seeds"] == [0, 1] and len(summary["runs"]) == 2
    assert (tmp_path / "seq" / "batch.json").is_file()
    single = train(compose_run("algo=matd3", "seed=1", *short), tmp_path / "single")
    assert rows(tmp_path / "seq" / "seed1") == rows(tmp_path / "single")
    assert summary["runs"][1]["final_eval"] == single["final_eval"]


def test_sac_takes_the_heuristics_demonstrations_into_its_replay():
    from uavvlc.learn.designs.demonstrations import Demonstrator

    loop, algorithm, env, run = loop_for("algo=isac", "design.demonstrations=40", "design.demonstration_noise=0")
    loop.collect_demonstrations()
    assert len(loop.replay) == 40  # 4 scenarios x 10 decisions
    first = loop.replay.buffers[0].storage[:40].reshape(4, 10)[:, 0]  # each scenario's first decision
    fresh = make_env(run, 4, seed=0)  # the same scenarios from their reset
    expected = Demonstrator(fresh, algorithm.split, run.design).action(fresh.reset())
    torch.testing.assert_close(first.get(("agents", "action")), expected.to(torch.float32))
