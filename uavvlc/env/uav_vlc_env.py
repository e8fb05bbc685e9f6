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

from uavvlc.config import ScenarioConfig
from uavvlc.env.allocation import allocate_power, associate
from uavvlc.env.channel import channel_gain
from uavvlc.env.kinematics import redraw_user_velocity, uav_slot, uniform_in_disk, user_slot
from uavvlc.env.observation import ObservationMap, observation_dim
from uavvlc.env.rates import interference_penalty, link_state, local_reward, outage_share

STATE_KEYS = ("uav_position", "uav_velocity", "uav_acceleration", "user_position", "user_velocity", "slot")
LINK_INFO_KEYS = ("channel_gain", "power", "sinr", "link_rate", "interference_intra", "interference_inter")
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
    ``done``/``terminated``/``truncated`` ``[B, 1]``, the physical state under ``("state", ...)`` and
    the step's diagnostics under ``("info", ...)``.
    """

    _supports_set_state = True
    batch_locked = True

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
            agents=Composite(action=Bounded(-1.0, 1.0, (B, F, cfg.action_dim), dtype=dt), shape=(B, F)),
            shape=(B,),
            device=dev,
        )
        self.reward_spec = Composite(
            agents=Composite(reward=Unbounded((B, F, 1), dtype=dt), shape=(B, F)),
            global_reward=Unbounded((B, 1), dtype=dt),
            shape=(B,),
            device=dev,
        )
        self.done_spec = Composite(
            done=Categorical(2, (B, 1), dtype=torch.bool),
            terminated=Categorical(2, (B, 1), dtype=torch.bool),
            truncated=Categorical(2, (B, 1), dtype=torch.bool),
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
        gain = channel_gain(cfg.channel, state["uav_position"], state["user_position"])
        zeros_links = torch.zeros((B, F, M), dtype=dt, device=dev)
        observation = self.observation_map(
            state["uav_position"],
            state["uav_velocity"],
            state["user_position"],
            state["user_velocity"],
            gain,
            zeros_links,
            zeros_links,
            self._phase(state["slot"]),
        )
        info = {key: torch.zeros((B, F, M), dtype=dt, device=dev) for key in LINK_INFO_KEYS}
        info["channel_gain"] = gain
        info["association"] = torch.zeros((B, F, M), dtype=torch.bool, device=dev)
        info["user_rate"] = torch.zeros((B, M), dtype=dt, device=dev)
        info.update({key: torch.zeros((B, 1), dtype=dt, device=dev) for key in SCALAR_INFO_KEYS})
        not_done = torch.zeros((B, 1), dtype=torch.bool, device=dev)
        return self._output(observation, state, info, not_done, not_done)

    # step -------------------------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        cfg, dt = self.cfg, self.dtype
        M, S = cfg.num_users, cfg.slots_per_decision
        action = self._checked_action(tensordict.get(("agents", "action")))
        accel_action, assoc_action, power_action = action.split([3, M, M], dim=-1)

        uav_position = tensordict.get(("state", "uav_position"))
        uav_velocity = tensordict.get(("state", "uav_velocity"))
        uav_acceleration = tensordict.get(("state", "uav_acceleration"))
        user_position = tensordict.get(("state", "user_position"))
        user_velocity = tensordict.get(("state", "user_velocity"))
        slot = tensordict.get(("state", "slot"))

        # frame level: the acceleration (or, in the constant-velocity baseline, the velocity) is
        # set at a frame's first step and held; users redraw their velocity
        frame_start = (self._phase(slot) == 0).unsqueeze(-1)  # [B, 1, 1]
        if cfg.motion == "constant_acceleration":
            uav_acceleration = torch.where(frame_start, cfg.max_acceleration_axis * accel_action, uav_acceleration)
        else:
            uav_velocity = torch.where(frame_start, cfg.max_velocity_axis * accel_action, uav_velocity)
            uav_acceleration = torch.zeros_like(uav_acceleration)
        if bool(frame_start.any()):
            redrawn = redraw_user_velocity(cfg, user_velocity, self.rng)
            user_velocity = torch.where(frame_start, redrawn, user_velocity)

        # slot level: positions at the start of each of the step's slots, and after the last
        uav_track, user_track = [uav_position], [user_position]
        boundary_hits = torch.zeros(slot.shape, dtype=dt, device=slot.device)
        for _ in range(S):
            uav_position, uav_velocity, hit = uav_slot(cfg, uav_position, uav_velocity, uav_acceleration)
            user_position, user_velocity = user_slot(cfg, user_position, user_velocity)
            boundary_hits = boundary_hits + hit.sum(-1, keepdim=True)
            uav_track.append(uav_position)
            user_track.append(user_position)
        gains = channel_gain(cfg.channel, torch.stack(uav_track, 1), torch.stack(user_track, 1))  # [B, S+1, F, M]
        gain_at_start, gain_next = gains[:, 0], gains[:, S]

        association = associate(cfg, assoc_action, gain_at_start)
        power = allocate_power(cfg, power_action, association)
        links = link_state(cfg, gains[:, :S], association.unsqueeze(1), power.unsqueeze(1))
        slot_user_rate = links.link_rate.sum(-2)  # [B, S, M]
        outage = _slot_mean(outage_share(cfg, slot_user_rate))  # [B]
        link_rate = _slot_mean(links.link_rate)
        interference_intra = _slot_mean(links.interference_intra)
        interference_inter = _slot_mean(links.interference_inter)

        reward = local_reward(cfg, link_rate, power, outage)  # [B, F]
        if cfg.global_reward == "interference":
            global_reward = _slot_mean(interference_penalty(cfg, links, association.unsqueeze(1))).unsqueeze(-1)
        else:
            global_reward = reward.sum(-1, keepdim=True)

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
            uav_position,
            uav_velocity,
            user_position,
            user_velocity,
            gain_next,
            interference_intra,
            interference_inter,
            self._phase(next_slot),
        )
        user_rate = link_rate.sum(-2)
        served_by = association.sum(-2)  # [B, M]
        info = {
            "channel_gain": gain_at_start,
            "association": association,
            "power": power,
            "sinr": _slot_mean(links.sinr),
            "link_rate": link_rate,
            "interference_intra": interference_intra,
            "interference_inter": interference_inter,
            "user_rate": user_rate,
            "total_rate": user_rate.sum(-1, keepdim=True),
            "total_power": power.sum((-2, -1)).unsqueeze(-1),
            "outage_fraction": outage.unsqueeze(-1),
            "comp_users": (served_by >= 2).sum(-1, keepdim=True).to(dt),
            "served_users": (served_by >= 1).sum(-1, keepdim=True).to(dt),
            "boundary_hits": boundary_hits,
        }
        out = self._output(observation, state, info, truncated, torch.zeros_like(truncated))
        out.set(("agents", "reward"), reward.unsqueeze(-1))
        out.set("global_reward", global_reward)
        return out

    # helpers ----------------------------------------------------------------------------------
    def _phase(self, slot: torch.Tensor) -> torch.Tensor:
        """Step index within the frame, ``[B, 1]``."""
        return (slot // self.cfg.slots_per_decision) % self.cfg.decisions_per_frame

    def _checked_action(self, action: torch.Tensor) -> torch.Tensor:
        expected = (self.cfg.num_uavs, self.cfg.action_dim)
        if action.shape[-2:] != expected:
            raise ValueError(
                f"('agents', 'action') has shape {list(action.shape)}, expected "
                f"[{self.batch_size[0]}, {expected[0]}, {expected[1]}] (F UAVs x (3 + 2M))"
            )
        if torch.isnan(action).any():
            raise ValueError("('agents', 'action') contains NaN")
        return action.to(self.dtype).clamp(-1.0, 1.0)

    def _output(self, observation, state, info, truncated, terminated) -> TensorDictBase:
        (B,), F = self.batch_size, self.cfg.num_uavs
        agents = TensorDict({"observation": observation}, batch_size=(B, F), device=self.device)
        return TensorDict(
            {
                "agents": agents,
                "state": TensorDict(state, batch_size=(B,), device=self.device),
                "info": TensorDict(info, batch_size=(B,), device=self.device),
                "done": truncated | terminated,
                "terminated": terminated,
                "truncated": truncated,
            },
            batch_size=(B,),
            device=self.device,
        )


def _slot_mean(per_slot: torch.Tensor) -> torch.Tensor:
    """Mean over the step's slots (dim 1); a view when the step covers one slot."""
    return per_slot[:, 0] if per_slot.shape[1] == 1 else per_slot.mean(1)
