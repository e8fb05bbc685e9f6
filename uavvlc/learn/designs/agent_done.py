"""The episode's end per agent, for the per-agent value targets (a collector's postproc).

The env has the episode end at the root only, ``[B, 1]``, as ``VmasEnv`` has it (every UAV's
episode ends together), so that TorchRL's own tools (its multi-agent scripts' ``DoneTransform``,
``RewardSum``, collectors' partial resets) meet the keys they expect. A per-agent value target
``r_f + gamma (1 - d) Q_f'`` needs ``d`` shaped like the agents' reward ``[..., F, 1]``:
:class:`AgentDone` writes it, as TorchRL's multi-agent scripts do.
"""

from __future__ import annotations

from collections.abc import Sequence

from tensordict import TensorDictBase, unravel_key
from tensordict.utils import NestedKey
from torchrl.envs import Transform


class AgentDone(Transform):
    """Write ``("next", *group, flag)`` for each root ``flag`` of ``done_keys``, expanded to the
    shape of ``("next", reward_key)`` (``reward_key = (*group, "reward")``).

    For a collector's ``postproc`` or a replay buffer's ``transform``: it reads and writes a whole
    batch of transitions (``[..., ]`` with a ``"next"`` entry); it is not an env transform.
    """

    def __init__(self, reward_key: NestedKey, done_keys: Sequence[NestedKey]):
        super().__init__()
        self.reward_key = unravel_key(reward_key)
        if isinstance(self.reward_key, str):
            raise ValueError(f"AgentDone: reward_key={self.reward_key!r}: allowed a nested key (group, name)")
        self.done_keys = [unravel_key(key) for key in done_keys]
        nested = [key for key in self.done_keys if not isinstance(key, str)]
        if nested:
            raise ValueError(f"AgentDone: done_keys {nested}: allowed root keys only (the env's episode end)")

    @classmethod
    def from_env(cls, env) -> AgentDone:
        """For an env of TorchRL's multi-agent conventions (``env.reward_key``, ``env.done_keys``)."""
        return cls(env.reward_key, env.done_keys)

    def agent_key(self, done_key: str) -> tuple[str, ...]:
        return (*self.reward_key[:-1], done_key)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        reward_shape = tensordict.get(("next", self.reward_key)).shape  # [..., F, 1]
        for key in self.done_keys:
            done = tensordict.get(("next", key))  # [..., 1]
            tensordict.set(("next", *self.agent_key(key)), done.unsqueeze(-2).expand(reward_shape))
        return tensordict
