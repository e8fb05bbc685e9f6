"""Seeds as a batch dimension (``train.seeds``): a batched loss and updater change nothing but the speed.

Seed k of a batched updater, started from the weights of seed k's single updater and fed the same
batches (injected here) and the same target-smoothing noise, ends with exactly that single
updater's weights, optimizer state and losses, bit for bit on CPU.
"""

import pytest
import torch
from hydra import compose, initialize_config_dir

from helpers import transitions
from uavvlc.env.streams import BlockGenerator
from uavvlc.learn.algorithms.ddpg_update import Updater, build_loss, summarize, summarize_seeds
from uavvlc.learn.config import control_split
from uavvlc.learn.config.compose import to_run_config
from uavvlc.learn.designs.env import make_env
from uavvlc.learn.networks.seed_state import load_seed_loss_states, seed_loss_state, seed_optimizer_state
from uavvlc.train import CONF_DIR

SMALL = [
    "train.actor_hidden=[16]",
    "train.local_critic_hidden=[16]",
    "train.global_critic_hidden=[16]",
    "train.batch_size=16",
    "scenario.num_uavs=2",
    "scenario.num_users=4",
]
CASES = {
    "modified": ["algo=modified"],
    "maddpg": ["algo=maddpg"],
    "dec_maddpg": ["algo=dec_maddpg"],
    "ddpg": ["algo=ddpg"],
    "twin_local": ["algo=modified", "algo.twin_local_critic=true"],
    "heuristic_allocation": ["algo=modified", "control.allocation=heuristic"],
}
SEEDS, UPDATES, NOISE_SEEDS = (5, 9), 6, (101, 202)


def run_config(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return to_run_config(compose(config_name="config", overrides=[*SMALL, *overrides]))


def single_updater(run, env, seed):
    torch.manual_seed(seed)
    loss = build_loss(env, run.algo, run.train, control_split(run.control, run.scenario))
    return Updater(loss, run.algo, run.train)


def seed_batches(run, seed, env):
    """``UPDATES`` batches of one seed's transitions (its own env stream), drawn by fixed indices."""
    data = transitions(make_env(run, 4, seed=seed), 12).select(*env_keys(run, env))
    generator = torch.Generator().manual_seed(seed)
    index = torch.randint(len(data), (UPDATES, run.train.batch_size), generator=generator)
    return [data[i] for i in index]


def env_keys(run, env):
    return single_updater(run, env, 0).loss.in_keys


@pytest.mark.parametrize("case", list(CASES))
def test_seed_k_of_a_batched_updater_follows_its_single_updater_exactly(case):
    run = run_config(*CASES[case])
    env = make_env(run, 4, seed=0)
    singles = [single_updater(run, env, seed) for seed in SEEDS]
    batches = [seed_batches(run, seed, env) for seed in SEEDS]
    noise = BlockGenerator.seeded(NOISE_SEEDS)
    split = control_split(run.control, run.scenario)
    loss = build_loss(env, run.algo, run.train, split, seeds=len(SEEDS), noise_generator=noise)
    load_seed_loss_states(loss, [single.loss.state_dict() for single in singles])
    batched = Updater(loss, run.algo, run.train)
    single_terms = []
    for seed, single, own in zip(NOISE_SEEDS, singles, batches, strict=True):
        torch.manual_seed(seed)  # the single run's smoothing noise: torch's global stream
        single_terms.append([summarize(single.step(batch)) for batch in own])
    batched_terms = [
        summarize_seeds(batched.step(torch.stack(pair)), len(SEEDS), loss.expanded_outputs)
        for pair in zip(*batches, strict=True)
    ]
    for k, single in enumerate(singles):
        assert [terms[k] for terms in batched_terms] == single_terms[k]
        ours = seed_loss_state(loss.state_dict(), single.loss.state_dict(), len(SEEDS), k)
        for key, value in single.loss.state_dict().items():
            assert torch.equal(ours[key], value), key
        for name in ("actor_optim", "critic_optim"):
            expected = getattr(single, name).state_dict()
            got = seed_optimizer_state(getattr(batched, name).state_dict(), len(SEEDS), k)
            assert got["param_groups"] == expected["param_groups"]
            for index, state in expected["state"].items():
                for key, value in state.items():
                    assert torch.equal(got["state"][index][key], value), (name, index, key)
