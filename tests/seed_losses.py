"""The SAC and PPO families built small (two UAVs, three users) for the checks of their
seed-batched losses against TorchRL's, and the tolerance those checks compare at."""

import torch
from hydra import compose, initialize_config_dir

from uavvlc.learn.algorithms import make_algorithm
from uavvlc.learn.compose import register_configs, to_run_config
from uavvlc.learn.config import CONF_DIR
from uavvlc.learn.designs.env import make_env

register_configs()


SMALL = ["train.actor_hidden=[16]", "train.local_critic_hidden=[16, 8]", "scenario.num_uavs=2", "scenario.num_users=3"]


AGENTS = {"reward": ("agents", "reward"), "done": ("agents", "done"), "terminated": ("agents", "terminated")}


def algorithm_for(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        run = to_run_config(compose(config_name="config", overrides=[*SMALL, *overrides]))
    torch.manual_seed(0)
    env = make_env(run, 4, seed=0)
    return make_algorithm(run, env, anneal_frames=1), env, run


def close(ours, theirs, what):
    torch.testing.assert_close(ours, theirs, rtol=2e-5, atol=2e-6, msg=what)
