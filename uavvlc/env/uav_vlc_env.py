"""The batched UAV-VLC-CoMP scenario as a TorchRL ``EnvBase`` (SPEC 1-7).

The env is stateless in TorchRL's sense: the physical state travels in the tensordict under
``("state", ...)`` (like TorchRL's Pendulum), so ``reset(td)`` can start from any given state and
partial resets are the library's masked merge. The env object keeps its random generator and,
for :meth:`render`, a reference to its last output. The physics of a step is
:mod:`uavvlc.env.dynamics`; the keys and specs are :mod:`uavvlc.env.specs` (TorchRL's multi-agent
conventions: one group ``"agents"``, ``env.reward_key == ("agents", "reward")``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

from uavvlc.config import ScenarioConfig
from uavvlc.env import dynamics
from uavvlc.env.actions import ACTION_HIGH, ACTION_LOW, ActionLayout, layout_of
from uavvlc.env.channel import channel_gain
from uavvlc.env.layout import batch_first, batch_last
from uavvlc.env.observation import ObservationMap
from uavvlc.env.specs import AGENT_INFO_KEYS, DONE_FLAGS, GROUP, LINK_INFO_KEYS, SCALAR_INFO_KEYS, make_specs
from uavvlc.env.state import STATE_KEYS, random_state, state_problems
from uavvlc.env.streams import BlockGenerator
from uavvlc.env.surrogate import Temperatures


class UavVlcEnv(EnvBase):
    """``B`` independent scenarios of ``F`` UAVs (the agents, group ``"agents"``) serving ``M`` moving users.

    Keys: ``("agents", "observation")`` ``[B, F, obs]``, ``("agents", "action")`` ``[B, F, 3 + 2M]``
    in ``[-1, 1]`` (layout: :attr:`action_layout`), ``("agents", "reward")`` ``[B, F, 1]``,
    ``"global_reward"`` ``[B, 1]`` (an observation entry, for the global critics),
    ``done``/``terminated``/``truncated`` ``[B, 1]`` (at the root only, as ``VmasEnv``), per-UAV
    diagnostics under ``("agents", "info")``, the physical state under ``("state", ...)`` and the
    step's diagnostics under ``("info", ...)``.
    """

    _supports_set_state = True
    batch_locked = True
    #: a rollout whose steps produce at least this many bytes is written straight into its result
    #: (see :meth:`rollout`); below it (small batches), TorchRL's own loop is about as fast
    direct_rollout_bytes = 1 << 20

    def __init__(
        self,
        scenario: ScenarioConfig | dict | None = None,
        batch_size: int | Sequence[int] = 1,
        device: str | torch.device = "cpu",
        seed: int | Sequence[int] | None = None,
    ):
        cfg = ScenarioConfig.from_node(scenario if scenario is not None else {})
        if isinstance(batch_size, int):
            batch_size = (batch_size,)
        batch_size = torch.Size(batch_size)
        if len(batch_size) != 1 or batch_size[0] < 1:
            raise ValueError(f"batch_size={list(batch_size)}: allowed a single integer >= 1 (the B scenarios)")
        super().__init__(device=device, batch_size=batch_size)
        self.cfg = cfg
        self.dtype = getattr(torch, cfg.dtype)
        self.observation_map = ObservationMap(cfg)
        specs = make_specs(cfg, batch_size[0], self.dtype, self.device)
        self.observation_spec, self.state_spec = specs.observation, specs.state
        self.action_spec, self.reward_spec, self.done_spec = specs.action, specs.reward, specs.done
        self.last_output: TensorDictBase | None = None  # what render() draws
        # the steps' surrogate gradients on the differentiable path (a learner may anneal them)
        self.temperatures = Temperatures.of(cfg.surrogate)
        # where rand_action draws: None, torch's global generator (TorchRL's convention); a
        # BlockGenerator, block k of the batch from its generator k (a batched run's seeds)
        self.action_generator: BlockGenerator | None = None
        self.rng = torch.Generator(device=self.device)
        if seed is None:
            self.rng.seed()
        elif isinstance(seed, int):
            self.set_seed(seed)
        else:  # one stream per block of the batch: block k as an env of its own seeded seed[k]
            self.rng = BlockGenerator.seeded(seed, self.device)
            self.rng.block_shape(batch_size)  # the blocks must be equal: a clear error here

    # multi-agent conventions of TorchRL (VmasEnv, PettingZooEnv) ---------------------------------
    @property
    def n_agents(self) -> int:
        return self.cfg.num_uavs

    @property
    def agent_names(self) -> list[str]:
        return [f"uav_{f}" for f in range(self.cfg.num_uavs)]

    @property
    def group_map(self) -> dict[str, list[str]]:
        """All UAVs in one group, ``"agents"``: its entries are ``("agents", ...)`` ``[B, F, ...]``."""
        return {GROUP: self.agent_names}

    @property
    def max_steps(self) -> int:
        """Decisions per episode (``T * K``); the episode then truncates."""
        return self.cfg.decisions_per_episode

    @property
    def action_layout(self) -> ActionLayout:
        return layout_of(self.cfg)

    def _set_seed(self, seed: int | None) -> None:
        if isinstance(self.rng, BlockGenerator):  # every block from seed: the same scenarios in each
            self.rng = BlockGenerator.seeded([int(seed or 0)] * self.rng.blocks, self.device)
            return
        self.rng = torch.Generator(device=self.device)
        self.rng.manual_seed(int(seed) if seed is not None else 0)

    # reset ------------------------------------------------------------------------------------
    def random_state(self) -> dict[str, torch.Tensor]:
        """A fresh start for every scenario: users and UAVs uniform over the disk, at rest."""
        return random_state(self.cfg, self.batch_size[0], self.rng, self.dtype, self.device)

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        state = self.random_state()
        # An exact start honours the given ("state", ...) entries. A partial reset (a "_reset"
        # mask, as sent by rollouts and collectors) draws fresh starts: TorchRL then keeps the
        # unmasked scenarios' entries from the input.
        partial = tensordict is not None and "_reset" in tensordict.keys()
        if kwargs.get("set_state") and tensordict is not None and not partial:
            state |= self._given_state(tensordict, state)
        cfg, (B,), dt, dev = self.cfg, self.batch_size, self.dtype, self.device
        F, M = cfg.num_uavs, cfg.num_users
        uav_position, user_position = batch_last(state["uav_position"]), batch_last(state["user_position"])
        gain = channel_gain(cfg.channel, uav_position, user_position, axis=-2)  # [F, M, B]
        zeros_links = torch.zeros((B, F, M), dtype=dt, device=dev)
        observation = self.observation_map(
            uav_position,
            state["uav_velocity"],
            user_position,
            state["user_velocity"],
            gain,
            zeros_links,
            zeros_links,
            dynamics.phase(cfg, state["slot"]),
        )
        info = {key: torch.zeros((B, F, M), dtype=dt, device=dev) for key in LINK_INFO_KEYS}
        info["channel_gain"] = batch_first(gain)
        info["association"] = torch.zeros((B, F, M), dtype=torch.bool, device=dev)
        info["user_rate"] = torch.zeros((B, M), dtype=dt, device=dev)
        info |= {key: torch.zeros((B, 1), dtype=dt, device=dev) for key in SCALAR_INFO_KEYS}
        agent_info = {key: torch.zeros((B, F, 1), dtype=dt, device=dev) for key in AGENT_INFO_KEYS}
        not_done = torch.zeros((B, 1), dtype=torch.bool, device=dev)
        global_reward = torch.zeros((B, 1), dtype=dt, device=dev)
        return self._output(observation, state, info, agent_info, global_reward, not_done)

    def _given_state(self, tensordict: TensorDictBase, drawn: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The ``("state", ...)`` entries of ``tensordict``, checked against the drawn state's shapes."""
        given = {}
        for key in STATE_KEYS:
            value = tensordict.get(("state", key), None)
            if value is None:
                continue
            if value.shape != drawn[key].shape:
                raise ValueError(
                    f"reset: ('state', '{key}') has shape {list(value.shape)}, expected {list(drawn[key].shape)}"
                )
            given[key] = value.to(device=self.device, dtype=drawn[key].dtype).clone()
        problems = state_problems(self.cfg, given)
        if problems:
            raise ValueError("reset(set_state=True): " + "; ".join(problems))
        return given

    # step -------------------------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self._checked_action(tensordict.get((GROUP, "action")))  # [B, F, 3 + 2M]
        state = {key: tensordict.get(("state", key)) for key in STATE_KEYS}
        if not self.cfg.differentiable:  # the fast path, whatever autograd records upstream
            action, state = action.detach(), {key: value.detach() for key, value in state.items()}
        out = dynamics.step(self.cfg, self.observation_map, self.rng, state, action, self.temperatures)
        return self._output(
            out.observation, out.state, out.info, out.agent_info, out.global_reward, out.truncated, out.reward
        )

    # rollout ----------------------------------------------------------------------------------
    def rollout(self, max_steps: int, policy=None, callback=None, **kwargs) -> TensorDictBase:
        """TorchRL's ``rollout``, with a faster way to collect the steps of large batches.

        TorchRL keeps every step's tensordict and stacks them all at the end: for a large batch
        that costs more than the steps themselves (each step's outputs are kept in fresh memory,
        then copied into a fresh stack, and a page fault on fresh memory is expensive). Without
        early stopping (``break_when_any_done=False``), options that change the loop, or a policy
        that TorchRL would have to wrap (an ``nn.Module`` that is not a TensorDictModule), this
        writes each step into the stacked result as it comes, so a step's outputs are freed (and
        their memory reused) at once. The result is the same as TorchRL's (tested).
        """
        if not self._direct_rollout(max_steps, policy, callback, kwargs):
            return super().rollout(max_steps, policy, callback, **kwargs)
        tensordict = kwargs.get("tensordict")
        policy = self.rand_action if policy is None else policy
        if kwargs.get("auto_reset", True):
            tensordict = self.reset(tensordict, set_state=kwargs.get("set_state"))
        elif tensordict is None:
            raise RuntimeError("tensordict must be provided when auto_reset is False")
        else:
            tensordict = self.maybe_reset(tensordict)
        result = buffers = None
        for i in range(max_steps):
            tensordict.update(policy(tensordict))
            if i == max_steps - 1:
                step = self.step(tensordict)
            else:
                step, tensordict = self.step_and_maybe_reset(tensordict)
            if result is None:  # the stacked layout of TorchRL's result, uninitialised
                result = step.unsqueeze(-1).expand(*self.batch_size, max_steps).apply(torch.empty_like)
                buffers = dict(result.items(True, True))
            _write_step(buffers, step, i)
        result.refine_names(..., "time")
        return result

    def _direct_rollout(self, max_steps: int, policy, callback, kwargs: dict) -> bool:
        """Whether :meth:`rollout` may take its own loop: no option that changes TorchRL's."""
        plain = {"auto_reset", "tensordict", "trust_policy", "set_state", "return_contiguous", "break_when_any_done"}
        if max_steps < 1 or callback is not None or not plain.issuperset(kwargs):
            return False
        if self.cfg.differentiable:  # TorchRL's loop keeps every step's graph (its writes would too, in place)
            return False
        if isinstance(policy, torch.nn.Module) and not isinstance(policy, TensorDictModuleBase):
            return False  # TorchRL wraps such a module to read and write the env's keys
        if kwargs.get("break_when_any_done") is not False:  # TorchRL's default (None) is True
            return False
        return self.step_bytes() >= self.direct_rollout_bytes

    def step_bytes(self) -> int:
        """Bytes of one step's tensordict (inputs and ``next``), from the specs."""
        if getattr(self, "step_bytes_cache", None) is None:
            specs = (self.full_observation_spec, self.full_done_spec)  # in the root and in next
            once = (self.full_action_spec, self.full_reward_spec)
            size = 0
            for spec, copies in [(s, 2) for s in specs] + [(s, 1) for s in once]:
                for leaf in spec.values(True, True):
                    size += copies * leaf.shape.numel() * leaf.dtype.itemsize
            self.step_bytes_cache = size
        return self.step_bytes_cache

    def rand_action(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        """TorchRL's ``rand_action``: the same numbers, from torch's global generator, ~5x faster.

        TorchRL's box sampler is ``uniform_() * (high - low) + low`` over spec-shaped bound
        tensors, then re-checks the bounds; for the [-1, 1] box that is ``u * 2 - 1``, which cannot
        leave it. (tests/env/test_uav_vlc_env.py checks the draws are TorchRL's.)
        """
        (B,) = self.batch_size
        if self.action_generator is None:
            action = self._uniform_action(B)
        else:  # block k from its stream (a batched run: each seed's random actions its own)
            blocks = self.action_generator
            action = torch.cat([self._uniform_action(B // blocks.blocks, g) for g in blocks.generators])
        draw = TensorDict({(GROUP, "action"): action}, batch_size=self.batch_size, device=self.device)
        if tensordict is None:
            return draw
        tensordict.update(draw)
        return tensordict

    def render(self, mode: str = "rgb_array", tensordict: TensorDictBase | None = None, **kwargs):
        """A top-down picture ``[H, W, 3]`` uint8 of one scenario of the last step (or ``tensordict``).

        UAVs (their ground cones), users, and the links of the last step's association; the
        keywords are :func:`uavvlc.env.render.draw`'s (``scenario``, ``size``, ``agent_index_focus``
        is accepted and ignored, as TorchRL's multi-agent scripts pass it).
        """
        from uavvlc.env.render import draw

        if mode != "rgb_array":
            raise ValueError(f"render(mode={mode!r}): allowed 'rgb_array'")
        source = tensordict if tensordict is not None else self.last_output
        if source is None:
            raise RuntimeError("render: nothing to draw yet (reset or step the env first, or pass a tensordict)")
        kwargs.pop("agent_index_focus", None)
        return draw(self.cfg, source, **kwargs)

    # helpers ----------------------------------------------------------------------------------
    def _uniform_action(self, batch: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``[batch, F, 3 + 2M]`` uniform in [-1, 1] from ``generator`` (None: torch's global one)."""
        shape = (batch, self.cfg.num_uavs, self.cfg.action_dim)
        action = torch.empty(shape, dtype=self.dtype, device=self.device).uniform_(generator=generator)
        return action.mul_(ACTION_HIGH - ACTION_LOW).add_(ACTION_LOW)

    def _checked_action(self, action: torch.Tensor) -> torch.Tensor:
        expected = (self.cfg.num_uavs, self.cfg.action_dim)
        if action.shape[-2:] != expected:
            raise ValueError(
                f"('agents', 'action') has shape {list(action.shape)}, expected "
                f"[{self.batch_size[0]}, {expected[0]}, {expected[1]}] (F UAVs x (3 + 2M))"
            )
        action = action.to(self.dtype).clamp(ACTION_LOW, ACTION_HIGH)
        # clamping keeps NaN and makes every other entry finite: the sum is NaN iff one is
        if bool(action.sum().isnan()):
            raise ValueError("('agents', 'action') contains NaN")
        return action

    def _output(self, observation, state, info, agent_info, global_reward, truncated, reward=None) -> TensorDictBase:
        """The output tensordict of a reset (``reward`` None) or a step."""
        (B,), F = self.batch_size, self.cfg.num_uavs
        terminated = torch.zeros_like(truncated)  # episodes only truncate
        flags = dict(zip(DONE_FLAGS, (truncated | terminated, terminated, truncated), strict=True))
        agents = {"observation": observation, "info": agent_info}
        if reward is not None:
            agents["reward"] = reward
        agents = TensorDict(agents, batch_size=(B, F), device=self.device)
        root = {GROUP: agents, "state": state, "info": info, "global_reward": global_reward, **flags}
        out = TensorDict(root, batch_size=self.batch_size, device=self.device)
        self.last_output = out
        return out


def _write_step(buffers: dict, step: TensorDictBase, index: int) -> None:
    """Copy one step's entries into slot ``index`` of the stacked result's buffers."""
    written = 0
    for key, value in step.items(True, True):
        buffers[key].select(1, index).copy_(value)  # a key that TorchRL's stack would not have raises
        written += 1
    if written != len(buffers):
        raise RuntimeError(f"rollout: step {index} has {written} entries, the first step {len(buffers)}")
