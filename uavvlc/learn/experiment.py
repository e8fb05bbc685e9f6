"""One training run (SPEC 8): an :class:`Experiment` built from a run config, then :meth:`fit`.

The loop reads top to bottom: collect one frame (K decisions of every scenario), store it,
update, log the frame's row, evaluate every ``eval_every_frames``, checkpoint, and honour a
signal; at the end, the whole-episode evaluation of the learned policy and of the references
([D14]) and ``summary.json``. The parts are built by small ``_setup_*`` methods (as BenchMARL's
``Experiment``); :meth:`state_dict` is the checkpoint and :meth:`load_state_dict` the resume.
"""

from __future__ import annotations

import json
import signal
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from omegaconf import OmegaConf
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import AdditiveGaussianModule

from uavvlc.env import UavVlcEnv
from uavvlc.learn import checkpoint
from uavvlc.learn.config import RunConfig
from uavvlc.learn.dashboard import ProgressBar, close_dashboard, make_dashboard
from uavvlc.learn.evaluation import evaluate
from uavvlc.learn.metrics import CsvTable, env_metrics
from uavvlc.learn.models import ACTION
from uavvlc.learn.summary import run_summary
from uavvlc.learn.torchrl_adapter import collector_carrier, restore_collector_carrier
from uavvlc.learn.update import NonFiniteLoss, Updater, build_loss, summarize
from uavvlc.policies import HeuristicPolicy, RandomPolicy


@dataclass
class Progress:
    """The run's counters (a checkpoint's ``progress``)."""

    frame: int = 0
    decisions: int = 0
    updates: int = 0
    owed_updates: float = 0.0  # fractional updates carried to the next frame


class Experiment:
    """Env, networks, loss, exploration, collector, buffer and logging of one run."""

    def __init__(self, run: RunConfig, output_dir: str | Path, stop_after_frames: int | None = None):
        self.run, self.out = run, Path(output_dir)
        self.stop_after_frames = stop_after_frames  # acts like a SIGTERM after that many frames (tests)
        hp = run.train
        if hp.threads:
            torch.set_num_threads(hp.threads)
        torch.manual_seed(run.seed)
        self.decisions_per_frame = hp.num_envs * run.scenario.decisions_per_frame  # one collector batch
        self.total_frames = max(1, hp.total_decisions // self.decisions_per_frame)
        self.anneal_frames = max(1, int(hp.exploration_anneal_fraction * self.total_frames))
        self.progress = Progress()
        self._setup_task()
        self._setup_algorithm()
        self._setup_exploration()
        self._setup_buffer()
        self.table = CsvTable(self.out / "metrics.csv")
        self.stop_signal: str | None = None
        self.update_time = 0.0
        self.resume_state: dict | None = None  # a checkpoint to continue from (load_state_dict)

    # -- setup ---------------------------------------------------------------------------------
    def _setup_task(self) -> None:
        run, hp = self.run, self.run.train
        self.env = UavVlcEnv(run.scenario, batch_size=hp.num_envs, device=hp.device, seed=run.seed)
        self.eval_env = UavVlcEnv(run.scenario, batch_size=hp.eval_envs, device=hp.device, seed=hp.eval_seed)
        self.final_env = UavVlcEnv(run.scenario, batch_size=hp.final_eval_envs, device=hp.device, seed=hp.eval_seed)

    def _setup_algorithm(self) -> None:
        self.loss = build_loss(self.env, self.run.algo, self.run.train)
        self.updater = Updater(self.loss, self.run.algo, self.run.train)

    def _setup_exploration(self) -> None:
        hp = self.run.train
        self.noise = AdditiveGaussianModule(
            spec=self.env.full_action_spec_unbatched,
            sigma_init=float(hp.exploration_sigma_init),
            sigma_end=float(hp.exploration_sigma_end),
            annealing_num_steps=self.anneal_frames,
            action_key=ACTION,
        )

    def _setup_buffer(self) -> None:
        # batches of train.batch_size are drawn by the updater (Updater.run), a frame's at once
        storage = LazyTensorStorage(self.run.train.buffer_size, device=self.env.device)
        self.buffer = TensorDictReplayBuffer(storage=storage)

    def _setup_collector(self) -> None:
        remaining = max(1, self.total_frames - self.progress.frame)
        self.collector = Collector(
            self.env,
            TensorDictSequential(self.loss.actor_network, self.noise),
            frames_per_batch=self.decisions_per_frame,
            total_frames=remaining * self.decisions_per_frame,
            init_random_frames=max(0, self.run.train.init_random_decisions - self.progress.decisions),
            auto_register_policy_transforms=False,
        )

    # -- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "loss": self.loss.state_dict(),
            "updater": self.updater.state_dict(),
            "buffer": self.buffer.state_dict(),
            "noise": self.noise.state_dict(),
            "progress": asdict(self.progress),
            "rows": self.table.rows,
            "carrier": collector_carrier(self.collector),
            "env_rng": self.env.rng.get_state(),
            "torch_rng": torch.get_rng_state(),
            "config": OmegaConf.to_container(OmegaConf.structured(self.run)),
        }

    def load_state_dict(self, state: dict) -> None:
        """Continue exactly where ``state`` was taken (call before :meth:`fit`)."""
        self.loss.load_state_dict(state["loss"])
        self.updater.load_state_dict(state["updater"])
        self.buffer.load_state_dict(state["buffer"])
        self.noise.load_state_dict(state["noise"])
        self.progress = Progress(**state["progress"])
        self.table = CsvTable(self.out / "metrics.csv", state["rows"])  # written when fit starts
        self.resume_state = state

    def save(self, name: str) -> Path:
        return checkpoint.save_atomic(self.state_dict(), self.out / "checkpoints" / name)

    # -- the loop ------------------------------------------------------------------------------
    def fit(self) -> dict:
        """Train to ``train.total_decisions``; returns the summary (also written as summary.json)."""
        self._setup_collector()
        resume = self.resume_state
        if resume is not None:
            self.table.rewrite()
            restore_collector_carrier(self.collector, resume["carrier"])
            self.env.rng.set_state(resume["env_rng"])
            torch.set_rng_state(resume["torch_rng"])
        remaining = self.total_frames - self.progress.frame
        dashboard = make_dashboard(self.run, self.out)
        bar = ProgressBar(self.run.progress, remaining)
        previous = {sig: signal.signal(sig, self._on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
        start = time.perf_counter()
        try:
            for data in self.collector if remaining > 0 else []:
                row = self._train_on(data, start)
                self._log(row, dashboard, bar)
                if self._checkpoint_or_stop():
                    break
            final = self.out / "checkpoints" / ("last.pt" if self.stop_signal else "final.pt")
            if not self.stop_signal:
                self.save("final.pt")
        finally:
            self.collector.shutdown()
            close_dashboard(dashboard, self.run.logger.backend)
            bar.close()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        timing = {"elapsed_s": time.perf_counter() - start, "update_time_s": self.update_time}
        summary = run_summary(self.table.rows, self._final_evaluations(), final, timing, self.stop_signal)
        (self.out / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary

    def _train_on(self, data, start: float) -> dict:
        """Store one frame, run the updates it is owed, and return its metrics row."""
        hp, progress = self.run.train, self.progress
        self.buffer.extend(data.select(*self.loss.in_keys).reshape(-1))
        progress.decisions += data.numel()
        progress.frame += 1
        losses: dict[str, float] = {}
        if progress.decisions >= hp.init_random_decisions and len(self.buffer) >= hp.batch_size:
            progress.owed_updates += hp.updates_per_decision * self.decisions_per_frame
            due = int(progress.owed_updates)
            progress.owed_updates -= due
            losses = self._update(due)
        self.noise.sigma.fill_(self._sigma(progress.frame))
        self.collector.update_policy_weights_()
        elapsed = time.perf_counter() - start
        row = {"frame": progress.frame, "decisions": progress.decisions, "updates": progress.updates}
        row |= env_metrics(data, "train/") | {f"train/{k}": v for k, v in losses.items()}
        row |= {"decisions_per_s": progress.decisions / elapsed, "updates_per_s": progress.updates / elapsed}
        row["exploration_sigma"] = float(self.noise.sigma)
        return row

    def _update(self, due: int) -> dict[str, float]:
        tic = time.perf_counter()
        try:
            terms = self.updater.run(self.buffer, due)
        except NonFiniteLoss as err:
            self.progress.updates = self.updater.updates  # the parameters are those before the bad update
            path = self.save("last_good.pt")
            raise NonFiniteLoss(f"{err}: stopped; last good state in {path}") from None
        self.progress.updates = self.updater.updates
        self.update_time += time.perf_counter() - tic
        return summarize(terms) if terms is not None else {}

    def _log(self, row: dict, dashboard, bar: ProgressBar) -> None:
        frames_per_episode = self.run.scenario.frames_per_episode
        if self.progress.frame % frames_per_episode == 0:  # an episode ended: its means
            episode = self.table.rows[max(0, len(self.table.rows) - frames_per_episode + 1) :] + [row]
            for key in [k for k in row if k.startswith("train/")]:
                values = [r[key] for r in episode if key in r]
                row[f"episode/{key[6:]}"] = sum(values) / len(values)
        frame = self.progress.frame
        if frame % self.run.train.eval_every_frames == 0 or frame == self.total_frames:
            row |= {
                f"eval/{k}": v
                for k, v in evaluate(self.loss.actor_network, self.eval_env, self.run.train.eval_seed).items()
            }
        self.table.append(row)
        if dashboard is not None:
            dashboard.log_metrics({k: v for k, v in row.items() if k != "frame"}, step=frame)
        bar.update(row)

    def _checkpoint_or_stop(self) -> bool:
        if self.progress.frame % self.run.train.checkpoint_every_frames == 0:
            self.save("last.pt")
        if self.stop_after_frames is not None and self.progress.frame >= self.stop_after_frames:
            self.stop_signal = "stop_after_frames"
        if not self.stop_signal:
            return False
        path = self.save("last.pt")
        print(f"\n{self.stop_signal} received: checkpoint written to {path}; resume with resume={path}")
        return True

    def _on_signal(self, signum, _frame) -> None:
        self.stop_signal = signal.Signals(signum).name

    def _sigma(self, frame: int) -> float:
        hp = self.run.train
        done = min(1.0, frame / self.anneal_frames)
        return hp.exploration_sigma_init + (hp.exploration_sigma_end - hp.exploration_sigma_init) * done

    def _final_evaluations(self) -> dict:
        """[D14] on ``final_eval_envs`` held-out scenarios: the learned policy and the references."""
        if self.stop_signal:
            return {}
        env, seed = self.final_env, self.run.train.eval_seed
        return {
            "final": evaluate(self.loss.actor_network, env, seed),
            "random": evaluate(RandomPolicy(env, seed=seed), env, seed),
            "heuristic": evaluate(HeuristicPolicy(env), env, seed),
        }
