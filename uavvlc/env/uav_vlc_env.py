"""The batched UAV-VLC-CoMP scenario as a TorchRL ``EnvBase`` (SPEC 1-7).

The env is stateless in TorchRL's sense: the physical state travels in the tensordict under
``("state", ...)`` (like TorchRL's Pendulum), so ``reset(td)`` can start from any given state and
partial resets are the library's masked merge. The only thing the env object keeps is its
random generator. One step covers ``S = N / K`` slots; see docs/model.md for the exact order.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase
from torchrl.envs.utils import _make_compatible_policy

from uavvlc.config import ScenarioConfig
from uavvlc.env.allocation import allocate_power, select_links
from uavvlc.env.channel import channel_gain
from uavvlc.env.kinematics import frame_velocity, redraw_user_velocity, uav_slot, uniform_in_disk, user_slot
from uavvlc.env.layout import BATCH_LAST, float_mask
from uavvlc.env.observation import ObservationMap, observation_dim
from uavvlc.env.rates import interference_penalty, link_state, local_reward, outage_share

STATE_KEYS = ("uav_position", "uav_velocity", "uav_acceleration", "user_position", "user_velocity", "slot")
LINK_INFO_KEYS = ("channel_gain", "power", "sinr", "link_rate", "interference_intra", "interference_inter")
ACTION_LOW, ACTION_HIGH = -1.0, 1.0
SCALAR_INFO_KEYS = (
    "total_rate",
    "total_power",
    "outage_fraction",
    "comp_users",
    "served_users",
    "boundary_hits",
)


class UavVlcEnv(EnvBase):
    """``B`` independent scenarios of ``F`` UAVs serving ``M`` moving users.

    Keys: ``("agents", "observation")`` ``[B, F, obs]``, ``("agents", "action")`` ``[B, F, 3 + 2M]``
    in ``[-1, 1]``, ``("agents", "reward")`` ``[B, F, 1]``, ``"global_reward"`` ``[B, 1]``,
    ``done``/``terminated``/``truncated`` ``[B, 1]`` (and per agent under ``"agents"``, ``[B, F, 1]``),
    the physical state under ``("state", ...)`` and
    the step's diagnostics under ``("info", ...)``.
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
        seed: int | None = None,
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
        self._make_specs()
        self.rng = torch.Generator(device=self.device)
        if seed is None:
            self.rng.seed()
        else:
            self.set_seed(seed)

    # specs ------------------------------------------------------------------------------------
    def _make_specs(self) -> None:
        cfg, (B,), dt, dev = self.cfg, self.batch_size, self.dtype, self.device
        F, M = cfg.num_uavs, cfg.num_users
        state = Composite(
            uav_position=Unbounded((B, F, 3), dtype=dt),
            uav_velocity=Unbounded((B, F, 3), dtype=dt),
            uav_acceleration=Unbounded((B, F, 3), dtype=dt),
            user_position=Unbounded((B, M, 3), dtype=dt),
            user_velocity=Unbounded((B, M, 3), dtype=dt),
            slot=Unbounded((B, 1), dtype=torch.int64),
            shape=(B,),
        )
        info = Composite(
            {key: Unbounded((B, F, M), dtype=dt) for key in LINK_INFO_KEYS},
            association=Categorical(2, (B, F, M), dtype=torch.bool),
            user_rate=Unbounded((B, M), dtype=dt),
            **{key: Unbounded((B, 1), dtype=dt) for key in SCALAR_INFO_KEYS},
            shape=(B,),
        )
        self.observation_spec = Composite(
            agents=Composite(
                observation=Bounded(-1.0, 1.0, (B, F, observation_dim(cfg)), dtype=dt),
                shape=(B, F),
            ),
            state=state,
            info=info,
            shape=(B,),
            device=dev,
        )
        self.state_spec = Composite(state=state.clone(), shape=(B,), device=dev)
        self.action_spec = Composite(
            agents=Composite(action=Bounded(ACTION_LOW, ACTION_HIGH, (B, F, cfg.action_dim), dtype=dt), shape=(B, F)),
            shape=(B,),
            device=dev,
        )
        self.reward_spec = Composite(
            agents=Composite(reward=Unbounded((B, F, 1), dtype=dt), shape=(B, F)),
            global_reward=Unbounded((B, 1), dtype=dt),
            shape=(B,),
            device=dev,
        )
        flags = ("done", "terminated", "truncated")
        # the episode's end at the root [B, 1] and, as TorchRL's multi-agent envs have it, per
        # agent [B, F, 1] (shaped like the agents' reward: what a per-agent value target reads);
        # partial resets use the root "_reset" only (TorchRL drops nested resets under a root one)
        self.done_spec = Composite(
            {flag: Categorical(2, (B, 1), dtype=torch.bool) for flag in flags},
            agents=Composite({flag: Categorical(2, (B, F, 1), dtype=torch.bool) for flag in flags}, shape=(B, F)),
            shape=(B,),
            device=dev,
        )

    def _set_seed(self, seed: int | None) -> None:
        self.rng = torch.Generator(device=self.device)
        self.rng.manual_seed(int(seed) if seed is not None else 0)

    # reset ------------------------------------------------------------------------------------
    def random_state(self) -> dict[str, torch.Tensor]:
        """A fresh start for every scenario: users and UAVs uniform over the disk, at rest."""
        cfg, (B,), dt, dev = self.cfg, self.batch_size, self.dtype, self.device
        F, M = cfg.num_uavs, cfg.num_users
        uav_xy = uniform_in_disk(cfg, (B, F), self.rng, dt, dev)
        altitude = torch.rand((B, F, 1), generator=self.rng, dtype=dt, device=dev)
        altitude = cfg.altitude_min + (cfg.altitude_max - cfg.altitude_min) * altitude
        user_xy = uniform_in_disk(cfg, (B, M), self.rng, dt, dev)
        zeros_uav = torch.zeros((B, F, 3), dtype=dt, device=dev)
        return {
            "uav_position": torch.cat([uav_xy, altitude], dim=-1),
            "uav_velocity": zeros_uav,
            "uav_acceleration": zeros_uav.clone(),
            "user_position": torch.cat([user_xy, torch.zeros((B, M, 1), dtype=dt, device=dev)], dim=-1),
            "user_velocity": torch.zeros((B, M, 3), dtype=dt, device=dev),
            "slot": torch.zeros((B, 1), dtype=torch.int64, device=dev),
        }

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        state = self.random_state()
        # An exact start honours the given ("state", ...) entries. A partial reset (a "_reset"
        # mask, as sent by rollouts and collectors) draws fresh starts: TorchRL then keeps the
        # unmasked scenarios' entries from the input.
        partial = tensordict is not None and "_reset" in tensordict.keys()
        if kwargs.get("set_state") and tensordict is not None and not partial:
            for key in STATE_KEYS:
                given = tensordict.get(("state", key), None)
                if given is not None:
                    expected = state[key].shape
                    if given.shape != expected:
                        raise ValueError(
                            f"reset: ('state', '{key}') has shape {list(given.shape)}, expected {list(expected)}"
                        )
                    state[key] = given.to(device=self.device, dtype=state[key].dtype).clone()
        cfg, (B,), dt, dev = self.cfg, self.batch_size, self.dtype, self.device
        F, M = cfg.num_uavs, cfg.num_users
        uav_position, user_position = _batch_last(state["uav_position"]), _batch_last(state["user_position"])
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
            self._phase(state["slot"]),
        )
        info = {key: torch.zeros((B, F, M), dtype=dt, device=dev) for key in LINK_INFO_KEYS}
        info["channel_gain"] = _batch_first(gain)
        info["association"] = torch.zeros((B, F, M), dtype=torch.bool, device=dev)
        info["user_rate"] = torch.zeros((B, M), dtype=dt, device=dev)
        info.update({key: torch.zeros((B, 1), dtype=dt, device=dev) for key in SCALAR_INFO_KEYS})
        not_done = torch.zeros((B, 1), dtype=torch.bool, device=dev)
        return self._output(observation, state, info, not_done, not_done)

    # step -------------------------------------------------------------------------------------
    # The state and the outputs are batch-first ([B, F, 3], [B, F, M], ...). Inside, the link
    # physics runs batch-last ([S, F, M, B], see uavvlc.env.layout), with one transpose of each
    # input and output; the motion stays batch-first (small tensors, few corrections per slot).
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        cfg, dt = self.cfg, self.dtype
        M, S = cfg.num_users, cfg.slots_per_decision
        action = self._checked_action(tensordict.get(("agents", "action")))  # [B, F, 3 + 2M]
        link_action = _batch_last(action)  # [F, 3 + 2M, B]
        assoc_action, power_action = link_action[:, 3 : 3 + M], link_action[:, 3 + M :]  # [F, M, B]

        uav_position = tensordict.get(("state", "uav_position"))
        uav_velocity = tensordict.get(("state", "uav_velocity"))
        uav_acceleration = tensordict.get(("state", "uav_acceleration"))
        user_position = tensordict.get(("state", "user_position"))
        user_velocity = tensordict.get(("state", "user_velocity"))
        slot = tensordict.get(("state", "slot"))

        # frame level: the acceleration (or, in the constant-velocity baselines, the velocity) is
        # set at a frame's first step and held; users redraw their velocity
        frame_start = self._phase(slot) == 0  # [B, 1]
        if bool(frame_start.any()):
            # scenarios usually run in step: then every one is at a frame start and no mask is needed
            mask = None if bool(frame_start.all()) else frame_start.unsqueeze(-1)  # [B, 1, 1]
            if cfg.motion == "constant_acceleration":
                uav_acceleration = _masked(mask, cfg.max_acceleration_axis * action[..., :3], uav_acceleration)
            else:
                uav_velocity = _masked(mask, frame_velocity(cfg, uav_velocity, action[..., :3]), uav_velocity)
            user_velocity = _masked(mask, redraw_user_velocity(cfg, user_velocity, self.rng), user_velocity)
        if cfg.motion != "constant_acceleration":
            uav_acceleration = torch.zeros_like(uav_acceleration)

        # slot level: positions at the start of each of the step's slots, and after the last,
        # batch-last for the gains
        uav_track = uav_position.new_empty((S + 1, *_batch_last_shape(uav_position)))
        user_track = user_position.new_empty((S + 1, *_batch_last_shape(user_position)))
        _batch_last(uav_position, out=uav_track[0])
        _batch_last(user_position, out=user_track[0])
        boundary_hits = torch.zeros(slot.shape, dtype=dt, device=slot.device)
        for s in range(S):
            uav_position, uav_velocity, hit = uav_slot(cfg, uav_position, uav_velocity, uav_acceleration)
            user_position, user_velocity = user_slot(cfg, user_position, user_velocity)
            boundary_hits += hit.sum(-1, keepdim=True)
            _batch_last(uav_position, out=uav_track[s + 1])
            _batch_last(user_position, out=user_track[s + 1])
        gains = channel_gain(cfg.channel, uav_track, user_track, axis=-2)  # [S+1, F, M, B]
        gain_at_start, gain_next = gains[0], gains[S]

        selection = select_links(cfg, assoc_action, gain_at_start, BATCH_LAST)
        association = selection.association  # [F, M, B], 0/1
        power = allocate_power(cfg, power_action, association, BATCH_LAST)
        links = link_state(cfg, gains[:S], association, power, BATCH_LAST, served=selection.served)
        slot_user_rate = links.link_rate.sum(BATCH_LAST.uav)  # [S, M, B]
        outage = _slot_mean(outage_share(cfg, slot_user_rate, BATCH_LAST))  # [B]
        link_rate = _slot_mean(links.link_rate)
        interference_intra = _batch_first(_slot_mean(links.interference_intra))
        interference_inter = _batch_first(_slot_mean(links.interference_inter))

        reward = local_reward(cfg, link_rate, power, outage, BATCH_LAST)  # [F, B]
        if cfg.global_reward == "interference":
            global_reward = _slot_mean(interference_penalty(cfg, links, association, BATCH_LAST))  # [B]
        else:
            global_reward = reward.sum(0)

        next_slot = slot + S
        truncated = next_slot >= cfg.slots_per_frame * cfg.frames_per_episode
        state = {
            "uav_position": uav_position,
            "uav_velocity": uav_velocity,
            "uav_acceleration": uav_acceleration,
            "user_position": user_position,
            "user_velocity": user_velocity,
            "slot": next_slot,
        }
        observation = self.observation_map(
            uav_track[S],
            uav_velocity,
            user_track[S],
            user_velocity,
            gain_next,
            interference_intra,
            interference_inter,
            self._phase(next_slot),
        )
        user_rate = link_rate.sum(BATCH_LAST.uav)  # [M, B]
        served_by = association.sum(BATCH_LAST.uav)  # [M, B]
        info = {
            "channel_gain": _batch_first(gain_at_start),
            "association": _batch_first(association.bool()),  # a 1-byte transpose
            "power": _batch_first(power),
            "sinr": _batch_first(_slot_mean(links.sinr)),
            "link_rate": _batch_first(link_rate),
            "interference_intra": interference_intra,
            "interference_inter": interference_inter,
            "user_rate": _batch_first(user_rate),
            "total_rate": user_rate.sum(0).unsqueeze(-1),
            "total_power": power.sum((0, 1)).unsqueeze(-1),
            "outage_fraction": outage.unsqueeze(-1),
            "comp_users": float_mask(torch.ge, served_by, 2.0).sum(0).unsqueeze(-1),
            "served_users": float_mask(torch.ge, served_by, 1.0).sum(0).unsqueeze(-1),
            "boundary_hits": boundary_hits,
        }
        rewards = {"reward": _batch_first(reward).unsqueeze(-1), "global_reward": global_reward.unsqueeze(-1)}
        return self._output(observation, state, info, truncated, torch.zeros_like(truncated), rewards)

    # rollout ----------------------------------------------------------------------------------
    def rollout(self, max_steps: int, policy=None, callback=None, **kwargs) -> TensorDictBase:
        """TorchRL's ``rollout``, with a faster way to collect the steps of large batches.

        TorchRL keeps every step's tensordict and stacks them all at the end: for a large batch
        that costs more than the steps themselves (each step's outputs are kept in fresh memory,
        then copied into a fresh stack, and a page fault on fresh memory is expensive). Without
        early stopping (``break_when_any_done=False``) and options that change the loop, this
        writes each step into the stacked result as it comes, so a step's outputs are freed
        (and their memory reused) at once. The result is the same as TorchRL's.
        """
        if not self._direct_rollout(max_steps, callback, kwargs):
            return super().rollout(max_steps, policy, callback, **kwargs)
        tensordict = kwargs.get("tensordict")
        if policy is None:
            policy = self.rand_action
        else:
            policy = _make_compatible_policy(
                policy, self.observation_spec, env=self, fast_wrap=True, trust_policy=kwargs.get("trust_policy", False)
            )
        if kwargs.get("auto_reset", True):
            tensordict = self.reset(tensordict, set_state=kwargs.get("set_state"))
        elif tensordict is None:
            raise RuntimeError("tensordict must be provided when auto_reset is False")
        else:
            tensordict = self.maybe_reset(tensordict)
        result = buffers = None
        for i in range(max_steps):  # TorchRL's _rollout_nonstop, but copying each step out
            tensordict.update(policy(tensordict))
            if i == max_steps - 1:
                step = self.step(tensordict)
            else:
                step, tensordict = self.step_and_maybe_reset(tensordict)
            if result is None:  # the stacked layout of TorchRL's result, uninitialised
                result = step.unsqueeze(-1).expand(*self.batch_size, max_steps).apply(torch.empty_like)
                buffers = dict(result.items(True, True))
            written = 0
            for key, value in step.items(True, True):
                buffers[key].select(1, i).copy_(value)  # a key that TorchRL's stack would not have raises
                written += 1
            if written != len(buffers):
                raise RuntimeError(f"rollout: step {i} has {written} entries, the first step {len(buffers)}")
        result.refine_names(..., "time")
        return result

    def _direct_rollout(self, max_steps: int, callback, kwargs: dict) -> bool:
        """Whether :meth:`rollout` may take its own loop: no option that changes TorchRL's."""
        plain = {"auto_reset", "tensordict", "trust_policy", "set_state", "return_contiguous", "break_when_any_done"}
        if max_steps < 1 or callback is not None or not plain.issuperset(kwargs):
            return False
        if kwargs.get("break_when_any_done") is not False:  # TorchRL's default (None) is True
            return False
        return self._step_bytes() >= self.direct_rollout_bytes

    def _step_bytes(self) -> int:
        """Bytes of one step's tensordict (inputs and ``next``), from the specs."""
        if getattr(self, "_step_bytes_cache", None) is None:
            specs = (self.full_observation_spec, self.full_done_spec)  # in the root and in next
            once = (self.full_action_spec, self.full_reward_spec)
            size = 0
            for spec, copies in [(s, 2) for s in specs] + [(s, 1) for s in once]:
                for leaf in spec.values(True, True):
                    size += copies * leaf.shape.numel() * leaf.dtype.itemsize
            self._step_bytes_cache = size
        return self._step_bytes_cache

    def rand_action(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        """TorchRL's ``rand_action``: the same numbers, from torch's global generator, ~5x faster.

        TorchRL's box sampler is ``uniform_() * (high - low) + low`` over spec-shaped bound
        tensors, then re-checks the bounds; for the [-1, 1] box that is ``u * 2 - 1``, which cannot
        leave it. (tests/test_env_layout.py checks the draws are TorchRL's.)
        """
        (B,), F = self.batch_size, self.cfg.num_uavs
        shape, device = (B, F, self.cfg.action_dim), self.device
        action = torch.empty(shape, dtype=self.dtype, device=device).uniform_()
        action.mul_(ACTION_HIGH - ACTION_LOW).add_(ACTION_LOW)
        new = TensorDict._new_unsafe
        draw = new(
            {"agents": new({"action": action}, batch_size=torch.Size((B, F)), device=device)},
            batch_size=self.batch_size,
            device=device,
        )
        if tensordict is None:
            return draw
        tensordict.update(draw)
        return tensordict

    # helpers ----------------------------------------------------------------------------------
    def _phase(self, slot: torch.Tensor) -> torch.Tensor:
        """Step index within the frame, ``[B, 1]``."""
        return (slot // self.cfg.slots_per_decision) % self.cfg.decisions_per_frame

    def _step_proc_data(self, next_tensordict_out: TensorDictBase) -> TensorDictBase:
        # TorchRL reshapes rewards and fills in missing done entries here: _step returns every
        # entry in its spec's shape already, so only its type checks (when enabled) are left
        if self.run_type_checks:
            return super()._step_proc_data(next_tensordict_out)
        return next_tensordict_out

    def _checked_action(self, action: torch.Tensor) -> torch.Tensor:
        expected = (self.cfg.num_uavs, self.cfg.action_dim)
        if action.shape[-2:] != expected:
            raise ValueError(
                f"('agents', 'action') has shape {list(action.shape)}, expected "
                f"[{self.batch_size[0]}, {expected[0]}, {expected[1]}] (F UAVs x (3 + 2M))"
            )
        action = action.to(self.dtype).clamp(-1.0, 1.0)
        # clamping keeps NaN and makes every other entry finite: the sum is NaN iff one is
        if bool(action.sum().isnan()):
            raise ValueError("('agents', 'action') contains NaN")
        return action

    def _output(self, observation, state, info, truncated, terminated, rewards=None) -> TensorDictBase:
        """The output tensordict; ``rewards``: the step's ``reward`` ``[B, F, 1]`` and ``global_reward``."""
        # _new_unsafe: every entry is ours and of its spec's shape, so TensorDict's checks are skipped
        (B,), F = self.batch_size, self.cfg.num_uavs
        batch, device = self.batch_size, self.device
        new = TensorDict._new_unsafe
        done = truncated | terminated
        flags = {"done": done, "terminated": terminated, "truncated": truncated}
        agents = {"observation": observation}
        agents |= {flag: value.unsqueeze(-2).expand(B, F, 1).clone() for flag, value in flags.items()}
        if rewards is not None:
            agents["reward"] = rewards["reward"]
        root = {
            "agents": new(agents, batch_size=torch.Size((B, F)), device=device),
            "state": new(state, batch_size=batch, device=device),
            "info": new(info, batch_size=batch, device=device),
            **flags,
        }
        if rewards is not None:
            root["global_reward"] = rewards["global_reward"]
        return new(root, batch_size=batch, device=device)


def _batch_last_shape(x: torch.Tensor) -> tuple[int, ...]:
    return (*x.shape[1:], x.shape[0])


def _batch_last(x: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
    """``[B, *rest]`` -> contiguous ``[*rest, B]`` (into ``out`` if given).

    As one 2-D transpose of ``[B, prod(rest)]``: torch's blocked 2-D transpose copy is ~2x faster
    than a general permuted copy.
    """
    flat = x.reshape(x.shape[0], -1).t()
    if out is None:
        return flat.contiguous().view(_batch_last_shape(x))
    out.view(flat.shape).copy_(flat)
    return out


def _batch_first(x: torch.Tensor) -> torch.Tensor:
    """Contiguous ``[*rest, B]`` -> contiguous ``[B, *rest]``, as one 2-D transpose."""
    return x.reshape(-1, x.shape[-1]).t().contiguous().view(x.shape[-1], *x.shape[:-1])


def _masked(mask: torch.Tensor | None, new: torch.Tensor, old: torch.Tensor) -> torch.Tensor:
    """``new`` where ``mask`` (all of it when None), ``old`` elsewhere."""
    return new if mask is None else torch.where(mask, new, old)


def _slot_mean(per_slot: torch.Tensor) -> torch.Tensor:
    """Mean over the step's slots (dim 0); a view when the step covers one slot."""
    return per_slot[0] if per_slot.shape[0] == 1 else per_slot.mean(0)
