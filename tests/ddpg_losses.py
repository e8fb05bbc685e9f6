"""The paper's family's loss (``MultiAgentDDPGLoss``) on a small batch of real transitions, and
its networks' weights as the loss tests read and move them."""

import torch

from helpers import make_env, transitions
from uavvlc.learn.algorithms.ddpg import DdpgConfig, build_loss
from uavvlc.learn.compose import load_group_option
from uavvlc.learn.config import TrainConfig

SMALL = TrainConfig(actor_hidden=[32], local_critic_hidden=[32], global_critic_hidden=[32, 16])


def batch_and_loss(algo="modified", n=32, seed=0, **train):
    torch.manual_seed(seed)
    env = make_env(4, num_uavs=3, num_users=4)
    data = transitions(env, n // 4)
    hp = TrainConfig(**{**SMALL.__dict__, **train})
    return data, build_loss(env, load_group_option("algo", algo, DdpgConfig), hp)


def actor_weight(loss):
    """The first layer's stacked weight ``[F, obs, hidden]`` of the per-agent actors."""
    return loss.online_networks()["actor"].net.weight0


def perturb_targets(loss, scale=0.3):
    """Make every target network differ from its online network."""
    with torch.no_grad():
        for net in loss.target_networks().values():
            for param in net.parameters():
                param.add_(scale * torch.randn_like(param))
