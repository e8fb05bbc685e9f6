"""Evaluate a policy: ``python -m uavvlc.evaluate policy=heuristic|random|checkpoint:PATH [key=value ...]``.

A Hydra entry point over ``conf/`` (primary config ``conf/evaluate.yaml``, the ``scenario`` group
of training). It runs the policy deterministically on held-out scenarios through
:func:`uavvlc.train.evaluate`, the path training's ``eval/`` columns take, so learned and reference
policies are measured identically; it prints a per-metric table and writes ``evaluation.json``
into the run folder. With ``policy=checkpoint:PATH`` the scenario is the checkpoint's own, with
any ``scenario.key=value`` overrides applied on top (``scenario=NAME`` replaces it).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import hydra
from omegaconf import MISSING, DictConfig, OmegaConf

from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.env import UavVlcEnv
from uavvlc.learn.config import register_configs
from uavvlc.policies import CHECKPOINT_PREFIX, fit_checkpoint_policy, load_checkpoint_policy, make_policy
from uavvlc.train import CONF_DIR, evaluate


@dataclass
class EvaluateConfig:
    scenario: ScenarioConfig = MISSING
    policy: str = "heuristic"  # random | heuristic | checkpoint:PATH
    seed: int = 10_000  # held-out scenarios: train.eval_seed's default
    envs: int = 8  # scenarios evaluated side by side
    frames: int = 2  # frames of N slots per scenario
    device: str = "cpu"
    output_dir: str | None = None  # where evaluation.json goes; null: the Hydra run folder


def _register() -> None:
    from hydra.core.config_store import ConfigStore

    register_configs()
    ConfigStore.instance().store(name="evaluate_schema", node=EvaluateConfig)


_register()


def scenario_for(cfg: EvaluateConfig | DictConfig, checkpoint_scenario: ScenarioConfig, overrides) -> ScenarioConfig:
    """The checkpoint's scenario, with the command line's ``scenario...`` overrides applied on top."""
    keys = [item.split("=", 1)[0].lstrip("+~") for item in overrides]
    if "scenario" in keys:  # a scenario group chosen on the command line: it replaces the checkpoint's
        return ScenarioConfig.from_node(cfg.scenario)
    node = OmegaConf.structured(checkpoint_scenario)
    for key in keys:
        if key.startswith("scenario."):
            dotted = key[len("scenario.") :]
            OmegaConf.update(node, dotted, OmegaConf.select(cfg.scenario, dotted), merge=False)
    return ScenarioConfig.from_node(node)


def run_evaluation(cfg: EvaluateConfig | DictConfig, output_dir: str | Path, overrides=()) -> dict:
    """Evaluate ``cfg.policy``; write ``output_dir/evaluation.json`` and return what it holds.

    ``overrides``: the command line's overrides (to tell which scenario keys were set explicitly).
    """
    problems = [
        f"{key}={getattr(cfg, key)!r}: allowed an integer >= 1" for key in ("envs", "frames") if getattr(cfg, key) < 1
    ]
    if problems:
        raise ConfigError("invalid evaluate config:\n  " + "\n  ".join(problems))
    spec = str(cfg.policy)
    if spec.startswith(CHECKPOINT_PREFIX):
        actor, run = load_checkpoint_policy(spec, device=cfg.device)
        scenario = scenario_for(cfg, run.scenario, overrides)
        source = "checkpoint"
    else:
        scenario = ScenarioConfig.from_node(cfg.scenario)
        source = "config"
    env = UavVlcEnv(scenario, batch_size=cfg.envs, device=cfg.device, seed=cfg.seed)
    if spec.startswith(CHECKPOINT_PREFIX):
        policy = fit_checkpoint_policy(spec, actor, run, env)
    else:
        policy = make_policy(spec, env, seed=cfg.seed)
    metrics = evaluate(policy, env, cfg.frames, cfg.seed)
    result = {
        "policy": spec,
        "seed": int(cfg.seed),
        "envs": int(cfg.envs),
        "frames": int(cfg.frames),
        "decisions_per_scenario": cfg.frames * scenario.decisions_per_frame,
        "scenario_source": source,
        "scenario": scenario.to_dict(),
        "metrics": metrics,
    }
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "evaluation.json").write_text(json.dumps(result, indent=2))
    return result


def format_table(result: dict) -> str:
    s = result["scenario"]
    lines = [
        f"policy={result['policy']} on {result['envs']} held-out scenarios x {result['frames']} frames "
        f"(seed {result['seed']}; F={s['num_uavs']} UAVs, M={s['num_users']} users, scenario from "
        f"{result['scenario_source']})",
        "| metric | mean |",
        "|---|---|",
    ]
    lines += [f"| {name} | {value:.4f} |" for name, value in result["metrics"].items()]
    return "\n".join(lines)


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="evaluate")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    hydra_cfg = HydraConfig.get()
    output_dir = cfg.output_dir or hydra_cfg.runtime.output_dir
    try:
        result = run_evaluation(cfg, output_dir, overrides=list(hydra_cfg.overrides.task))
    except ConfigError as err:
        raise SystemExit(str(err)) from None
    print(format_table(result))
    print(f"written: {Path(output_dir) / 'evaluation.json'}")


if __name__ == "__main__":
    main()
