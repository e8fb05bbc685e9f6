"""Soft actor-critic on TorchRL's ``SACLoss``: ``masac`` (centralised critics ``Q_f(o_1..F, a_1..F)``)
and ``isac`` (``Q_f(o_f, a_f)``), as BenchMARL's masac and isac and TorchRL's
``sota-implementations/multiagent/sac.py`` build them.

Per UAV a TanhNormal actor and ``algo.num_qvalue_nets`` critics on the agents' own reward ``r_f``
(TD(0) targets from the target critics, ``train.tau``; n-step windows with ``train.n_step``, which
TorchRL's estimator discounts by ``gamma ** steps``), an entropy temperature learned toward
``algo.target_entropy``. One update is TorchRL's: the three losses summed, one backward, the
gradient clipped to ``algo.max_grad_norm``, one Adam step (learning rates ``train.lr_actor``,
``train.lr_critic``, ``algo.lr_alpha``), TorchRL's ``SoftUpdate``. Off-policy: the replay, the owed
updates and the n-step windows of :mod:`.off_policy`; it collects with the policy's own samples
(no added noise) after ``train.init_random_decisions`` uniform ones.
"""

from __future__ import annotations

from tensordict import TensorDictBase
from torchrl.objectives import SACLoss, SoftUpdate, ValueEstimators

from uavvlc.learn.algorithms.off_policy import OffPolicyAlgorithm
from uavvlc.learn.algorithms.summed_update import SummedLossUpdater, mean_action_norm
from uavvlc.learn.designs.control import HEURISTIC_ACTION
from uavvlc.learn.designs.nstep import AGENT_STEPS
from uavvlc.learn.networks.ddpg import ACTION, OBS
from uavvlc.learn.networks.probabilistic import STATE_ACTION_VALUE, make_probabilistic_actor, make_q_critic
from uavvlc.learn.networks.stacked import scale_output_layer

REWARD, DONE, TERMINATED = ("agents", "reward"), ("agents", "done"), ("agents", "terminated")


class SacFamily(OffPolicyAlgorithm):
    """masac and isac; see the module docstring."""

    def __init__(self, run, env, anneal_frames: int, seeds: list[int] | None = None):
        super().__init__(run, env, anneal_frames, seeds)
        self.loss = loss = self._make_loss()
        groups = [
            {"params": list(loss.actor_network_params.values(True, True)), "lr": self.hp.lr_actor},
            {"params": list(loss.qvalue_network_params.values(True, True)), "lr": self.hp.lr_critic},
        ]
        if not self.algo.fixed_alpha:
            groups.append({"params": [loss.log_alpha], "lr": self.algo.lr_alpha})
        self.updater = SummedLossUpdater(groups, self.algo.max_grad_norm, env.device, [run.seed])
        self.target_update = SoftUpdate(loss, tau=self.hp.tau)
        self._setup_data()

    @classmethod
    def make_actor(cls, run, env, seeds: int = 1):
        return make_probabilistic_actor(env, run.train.actor_hidden)

    def _make_loss(self) -> SACLoss:
        algo, hp = self.algo, self.hp
        actor = make_probabilistic_actor(self.env, hp.actor_hidden)
        if self.actor_scale != 1.0:  # a residual design's start near zero
            scale_output_layer(actor, self.actor_scale)
        critic = make_q_critic(
            self.env, hp.local_critic_hidden, algo.centralised_critic, self.split, self.critic_layer_norm
        )
        loss = SACLoss(
            actor_network=actor,
            qvalue_network=critic,
            num_qvalue_nets=algo.num_qvalue_nets,
            loss_function="l2",
            alpha_init=algo.alpha_init,
            fixed_alpha=algo.fixed_alpha,
            target_entropy="auto" if algo.target_entropy is None else algo.target_entropy,
            action_spec=self.env.full_action_spec_unbatched,
            delay_qvalue=True,
        )
        loss.set_keys(
            action=ACTION, state_action_value=STATE_ACTION_VALUE, reward=REWARD, done=DONE, terminated=TERMINATED
        )
        loss.make_value_estimator(ValueEstimators.TD0, gamma=hp.gamma)
        if hp.n_step > 1:  # the windows' length per agent, [n, F, 1] as the rewards
            loss.value_estimator.set_keys(steps_to_next_obs=AGENT_STEPS)
        return loss

    @property
    def in_keys(self) -> list:
        """What a stored transition keeps: what the loss reads, the next state's heuristic action
        under partial control (the target critics' executed action) and the n-step windows' lengths."""
        now = [OBS, ACTION]
        nxt = [OBS, REWARD, DONE, TERMINATED]
        if not self.split.full:
            now.append(HEURISTIC_ACTION)
            nxt.append(HEURISTIC_ACTION)
        if self.hp.n_step > 1:
            now.append(AGENT_STEPS)
        return [*now, *(("next", key) for key in nxt)]

    # -- the policies ----------------------------------------------------------------------------
    @property
    def actor(self):
        return self.loss.actor_network

    def collection_policy(self):
        return self.loss.actor_network

    # -- updates ---------------------------------------------------------------------------------
    def update(self, due: int, should_stop=None) -> tuple[TensorDictBase | None, int]:
        """``due`` updates on batches of ``train.batch_size``, drawn in one sample and split (the
        buffer does not change between them; see the paper family's ``Updater.run``)."""
        if due < 1:
            return None, 0
        terms, done, size = None, 0, self.hp.batch_size
        for batch in self.sampled.sample(due * size).split(size):
            if should_stop is not None and should_stop():
                break
            terms = self.step(batch)
            done += 1
        return terms, done

    def step(self, batch: TensorDictBase) -> TensorDictBase:
        """One update on ``batch``; the loss's outputs (detached)."""
        out = self.loss(batch)
        if self.updater.updates < self.burn_in:  # critic burn-in: the critics alone, the actor and alpha frozen
            total = out["loss_qvalue"]
        else:
            total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
        if self.action_penalty:
            out["loss_action"] = self.action_penalty * mean_action_norm(self.loss.actor_network, batch)
            total = total + out["loss_action"]
        self.updater.step(total, out)
        self.target_update.step()
        return out.detach()

    @property
    def updates(self) -> int:
        return self.updater.updates

    # -- checkpoints -----------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"loss": self.loss.state_dict(), "updater": self.updater.state_dict(), **self.replay_state()}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.updater.load_state_dict(state["updater"])
        self.load_replay_state(state)
