"""Train the UAVs: ``python -m uavvlc.train [algo=...] [train=quick|paper] [scenario.key=value ...]``.

One Hydra entry point over ``conf/``. The loop reads top to bottom: build the env, the policy,
the critics, the loss, the collector and the replay buffer, then collect one frame (K decisions
of every scenario) at a time, update, log, evaluate and checkpoint.
"""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import AdditiveGaussianModule

from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.env import UavVlcEnv
from uavvlc.learn import checkpoint
from uavvlc.learn.config import CONF_DIR, RunConfig, register_configs, validate_run
from uavvlc.learn.metrics import CsvTable, env_metrics
from uavvlc.learn.models import ACTION
from uavvlc.learn.update import NonFiniteLoss, Updater, build_loss, summarize
from uavvlc.policies import HeuristicPolicy, RandomPolicy

CONF_DIR = str(CONF_DIR)

register_configs()


def to_run_config(cfg: DictConfig | RunConfig) -> RunConfig:
    run = cfg if isinstance(cfg, RunConfig) else OmegaConf.to_object(cfg)
    run.scenario = ScenarioConfig.from_node(run.scenario)
    return validate_run(run)


def make_dashboard(run: RunConfig, out: Path):
    """A TorchRL logger for wandb (offline unless logger.wandb_mode says otherwise) or tensorboard."""
    backend = run.logger.backend
    if backend == "csv":
        return None
    from torchrl.record.loggers import get_logger

    name = out.name
    if backend == "wandb":
        return get_logger(
            "wandb",
            logger_name=str(out),
            experiment_name=name,
            wandb_kwargs={
                "project": run.logger.project,
                "mode": run.logger.wandb_mode,
                "config": OmegaConf.to_container(OmegaConf.structured(run)),
            },
        )
    return get_logger("tensorboard", logger_name=str(out / "tensorboard"), experiment_name=name)


def load_policy(path: str | Path, device: str = "cpu"):
    """The trained deterministic actor of a checkpoint, with the run config it was trained under."""
    saved = checkpoint.load(path)
    run = to_run_config(OmegaConf.merge(OmegaConf.structured(RunConfig), saved["config"]))
    env = UavVlcEnv(run.scenario, batch_size=1, device=device, seed=0)
    loss = build_loss(env, run.algo, run.train)
    loss.load_state_dict(saved["loss"])
    return loss.actor_network, run


def evaluate(policy, env: UavVlcEnv, frames: int, seed: int) -> dict[str, float]:
    """A deterministic policy (no exploration) on held-out scenarios, from a fixed seed.

    ``policy`` is any callable ``td -> td`` writing ``("agents", "action")``: a trained actor or a
    reference policy of :mod:`uavvlc.policies`. ``None`` is the random
    policy, seeded from ``seed``. Training and ``python -m uavvlc.evaluate`` both come through here.
    """
    if policy is None:
        policy = RandomPolicy(env, seed=seed)
    env.set_seed(seed)
    steps = frames * env.cfg.decisions_per_frame
    generator_state = torch.get_rng_state()
    torch.manual_seed(seed)  # a policy drawing from torch's generator stays off the training stream
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(steps, policy, break_when_any_done=False)
    torch.set_rng_state(generator_state)
    return env_metrics(data)


def train(cfg: DictConfig | RunConfig, output_dir: str | Path, stop_after_frames: int | None = None) -> dict:
    """Run one training job into ``output_dir``; returns its summary (also written as summary.json).

    ``stop_after_frames`` acts like a SIGTERM after that many frames (for tests of resume).
    """
    run = to_run_config(cfg)
    _check_logger_available(run.logger.backend)
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(OmegaConf.structured(run), out / "config.yaml")  # the resolved config, also outside Hydra
    scenario, algo, hp = run.scenario, run.algo, run.train
    if hp.threads:
        torch.set_num_threads(hp.threads)
    torch.manual_seed(run.seed)
    decisions_per_frame = hp.num_envs * scenario.decisions_per_frame  # one collector batch = one frame
    total_frames = max(1, hp.total_decisions // decisions_per_frame)
    updates_per_frame = hp.updates_per_decision * decisions_per_frame

    # --- env, networks, loss ------------------------------------------------------------------
    env = UavVlcEnv(scenario, batch_size=hp.num_envs, device=hp.device, seed=run.seed)
    eval_env = UavVlcEnv(scenario, batch_size=hp.eval_envs, device=hp.device, seed=hp.eval_seed)
    loss = build_loss(env, algo, hp)
    actor = loss.actor_network
    updater = Updater(loss, algo, hp)

    # --- exploration, collector, buffer -------------------------------------------------------
    anneal_frames = max(1, int(hp.exploration_anneal_fraction * total_frames))
    noise = AdditiveGaussianModule(
        spec=env.full_action_spec_unbatched,
        sigma_init=float(hp.exploration_sigma_init),
        sigma_end=float(hp.exploration_sigma_end),
        annealing_num_steps=anneal_frames,
        action_key=ACTION,
    )
    # batches of train.batch_size are drawn by the updater (Updater.run), a frame's at once
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(hp.buffer_size, device=env.device))

    state = {"frame": 0, "updates": 0, "decisions": 0, "owed_updates": 0.0}
    table = CsvTable(out / "metrics.csv")  # always; wandb / tensorboard in addition
    dashboard = make_dashboard(run, out)
    if run.resume:
        saved = checkpoint.load(run.resume)
        loss.load_state_dict(saved["loss"])
        updater.load_state_dict(saved["updater"])
        buffer.load_state_dict(saved["buffer"])
        noise.load_state_dict(saved["noise"])
        state = saved["state"]
        table = CsvTable(out / "metrics.csv", saved["rows"])
        table._rewrite()
    remaining_frames = total_frames - state["frame"]
    collector = Collector(
        env,
        TensorDictSequential(actor, noise),
        frames_per_batch=decisions_per_frame,
        total_frames=max(1, remaining_frames) * decisions_per_frame,
        init_random_frames=max(0, hp.init_random_decisions - state["decisions"]),
        auto_register_policy_transforms=False,
    )
    if run.resume:  # continue exactly where the checkpoint was taken
        collector._carrier.update(saved["carrier"])
        env.rng.set_state(saved["env_rng"])
        torch.set_rng_state(saved["torch_rng"])

    def save(name: str) -> Path:
        return checkpoint.save_atomic(
            {
                "loss": loss.state_dict(),
                "updater": updater.state_dict(),
                "buffer": buffer.state_dict(),
                "noise": noise.state_dict(),
                "state": dict(state),
                "rows": table.rows,
                "carrier": collector._carrier.clone(),
                "env_rng": env.rng.get_state(),
                "torch_rng": torch.get_rng_state(),
                "config": OmegaConf.to_container(OmegaConf.structured(run)),
            },
            out / "checkpoints" / name,
        )

    stop = {"signal": None}

    def on_signal(signum, _frame):
        stop["signal"] = signal.Signals(signum).name

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    # the SPEC 10 references on the same held-out scenarios, through the same evaluation
    references = {
        name: evaluate(policy, eval_env, hp.eval_frames, hp.eval_seed)
        for name, policy in (("random", None), ("heuristic", HeuristicPolicy(eval_env)))
    }
    progress = _progress(run, remaining_frames)
    start = time.perf_counter()
    update_time = 0.0
    try:
        # --- the loop: one frame of every scenario per iteration ------------------------------
        for data in collector if remaining_frames > 0 else []:
            buffer.extend(data.select(*loss.in_keys).reshape(-1))
            state["decisions"] += data.numel()
            state["frame"] += 1
            losses: dict[str, float] = {}
            if state["decisions"] >= hp.init_random_decisions and len(buffer) >= hp.batch_size:
                state["owed_updates"] += updates_per_frame
                due = int(state["owed_updates"])
                state["owed_updates"] -= due
                tic = time.perf_counter()
                try:
                    terms = updater.run(buffer, due)
                except NonFiniteLoss as err:
                    state["updates"] = updater.updates  # the parameters are those before the bad update
                    path = save("last_good.pt")
                    raise NonFiniteLoss(f"{err}: stopped; last good state in {path}") from None
                state["updates"] = updater.updates
                losses = summarize(terms) if terms is not None else {}
                update_time += time.perf_counter() - tic
            noise.sigma.fill_(_sigma(hp, state["frame"], anneal_frames))
            collector.update_policy_weights_()

            row = {"frame": state["frame"], "decisions": state["decisions"], "updates": state["updates"]}
            row |= env_metrics(data, "train/") | {f"train/{k}": v for k, v in losses.items()}
            elapsed = time.perf_counter() - start
            row |= {"decisions_per_s": state["decisions"] / elapsed, "updates_per_s": state["updates"] / elapsed}
            row["exploration_sigma"] = float(noise.sigma)
            if state["frame"] % scenario.frames_per_episode == 0:  # an episode ended: its means
                earlier = max(0, len(table.rows) - scenario.frames_per_episode + 1)
                episode = table.rows[earlier:] + [row]
                for key in [k for k in row if k.startswith("train/")]:
                    values = [r[key] for r in episode if key in r]
                    row[f"episode/{key[6:]}"] = sum(values) / len(values)
            if state["frame"] % hp.eval_every_frames == 0 or state["frame"] == total_frames:
                row |= {f"eval/{k}": v for k, v in evaluate(actor, eval_env, hp.eval_frames, hp.eval_seed).items()}
            table.append(row)
            if dashboard is not None:
                dashboard.log_metrics({k: v for k, v in row.items() if k != "frame"}, step=state["frame"])
            progress.update(row)
            if state["frame"] % hp.checkpoint_every_frames == 0:
                save("last.pt")
            if stop_after_frames is not None and state["frame"] >= stop_after_frames:
                stop["signal"] = "stop_after_frames"
            if stop["signal"]:
                path = save("last.pt")
                print(f"\n{stop['signal']} received: checkpoint written to {path}; resume with resume={path}")
                break
        final = save("final.pt") if not stop["signal"] else out / "checkpoints" / "last.pt"
    finally:
        collector.shutdown()
        if dashboard is not None and run.logger.backend == "wandb":
            dashboard.experiment.finish()
        progress.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    summary = _summary(table.rows, references, final, update_time, start, scenario)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def _check_logger_available(backend: str) -> None:
    import importlib.util

    package = {"wandb": "wandb", "tensorboard": "tensorboard"}.get(backend)
    if package and importlib.util.find_spec(package) is None:
        raise ConfigError(f"logger={backend} needs the {package} package: pip install {package}")


def _sigma(hp, frame: int, anneal_frames: int) -> float:
    progress = min(1.0, frame / anneal_frames)
    return hp.exploration_sigma_init + (hp.exploration_sigma_end - hp.exploration_sigma_init) * progress


def _summary(rows, references, final, update_time, start, scenario) -> dict:
    window = max(1, len(rows) // 10)
    first = [r["train/reward"] for r in rows[:window]]
    last = [r["train/reward"] for r in rows[-window:]]
    evals = [r for r in rows if "eval/reward" in r]
    elapsed = time.perf_counter() - start
    last_row = rows[-1] if rows else {}
    return {
        "frames": len(rows),
        "decisions": last_row.get("decisions", 0),
        "updates": last_row.get("updates", 0),
        "first_frames_reward": sum(first) / len(first) if first else None,
        "last_frames_reward": sum(last) / len(last) if last else None,
        "random_policy_eval_reward": references["random"]["reward"],
        "final_eval": {k[5:]: v for k, v in evals[-1].items() if k.startswith("eval/")} if evals else None,
        "random_policy_eval": references["random"],
        "heuristic_policy_eval": references["heuristic"],
        "elapsed_s": elapsed,
        "update_time_s": update_time,
        "checkpoint": str(final),
        "decisions_per_frame_per_scenario": scenario.decisions_per_frame,
    }


class _progress:
    """A tqdm bar with reward, rate and power (plain lines when progress=false)."""

    def __init__(self, run: RunConfig, frames: int):
        self.bar = None
        if run.progress:
            from tqdm import tqdm

            self.bar = tqdm(total=frames, unit="frame", dynamic_ncols=True)

    def update(self, row: dict) -> None:
        if self.bar is not None:
            self.bar.set_postfix(
                reward=f"{row['train/reward']:.3f}",
                rate=f"{row['train/total_rate_mbps']:.1f}Mb/s",
                power=f"{row['train/total_power_w']:.1f}W",
            )
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> None:
    import traceback

    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    hydra_cfg = HydraConfig.get()
    output_dir = Path(hydra_cfg.runtime.output_dir)
    try:
        summary = train(cfg, output_dir)
    except Exception as err:
        if hydra_cfg.mode != RunMode.MULTIRUN:
            if isinstance(err, ConfigError):
                raise SystemExit(str(err)) from None
            raise
        # in a sweep, one failed job must not stop or corrupt the others: record it and go on
        # (the report marks a job folder with error.txt and no summary.json as failed)
        (output_dir / "error.txt").write_text(traceback.format_exc())
        print(f"job {hydra_cfg.job.num} failed; traceback in {output_dir / 'error.txt'}")
        return
    print(
        f"reward: first frames {summary['first_frames_reward']:.4f} -> last frames "
        f"{summary['last_frames_reward']:.4f}; random policy {summary['random_policy_eval_reward']:.4f}; "
        f"heuristic {summary['heuristic_policy_eval']['reward']:.4f}; "
        f"final eval {summary['final_eval']['reward'] if summary['final_eval'] else float('nan'):.4f}"
    )


if __name__ == "__main__":
    main()
