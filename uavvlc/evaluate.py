"""Evaluate a policy: ``python -m uavvlc.evaluate policy=heuristic|ceiling|random|checkpoint:PATH [key=value ...]``.

A Hydra entry point over ``conf/`` (primary config ``conf/evaluate.yaml``, the ``scenario`` group
of training). It runs the policy deterministically for whole episodes from reset on held-out
scenarios ([D14]) through :func:`uavvlc.learn.evaluation.episodes.evaluate`, the path training's final
evaluation and its references take, so learned and reference policies are measured identically;
it prints the episode and steady-state means with their spread over the scenarios and writes
``evaluation.json`` into the run folder. With ``policy=checkpoint:PATH`` the scenario is the
checkpoint's own, with any ``scenario.key=value`` overrides applied on top (``scenario=NAME``
replaces it), and so is its partial control [D15]; ``policy=random control.motion=heuristic``
draws only the allocation (``control.allocation=heuristic``: only the motion), the heuristic the rest.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import hydra
from omegaconf import MISSING, DictConfig, OmegaConf

from uavvlc.config import ConfigError, ScenarioConfig
from uavvlc.env import UavVlcEnv
from uavvlc.learn.compose import register_configs
from uavvlc.learn.config import (
    CONF_DIR,
    MAX_SEED,
    SEEDS,
    ControlConfig,
    control_split,
    device_problem,
)
from uavvlc.learn.designs.env import with_control
from uavvlc.learn.evaluation.episodes import ENV_METRICS, evaluate, load_checkpoint_policy, make_policy
from uavvlc.learn.evaluation.placement import BoundSearch, placement_bound
from uavvlc.learn.records.checkpoint import CheckpointError
from uavvlc.learn.records.run_folder import discard_failed_start
from uavvlc.policies import CHECKPOINT_PREFIX


@dataclass
class EvaluateConfig:
    scenario: ScenarioConfig = MISSING
    policy: str = "heuristic"  # random | heuristic | ceiling | checkpoint:PATH
    # [D15] for policy=random: the part it draws (the heuristic the rest); a checkpoint has its own
    control: ControlConfig = field(default_factory=ControlConfig)
    seed: int = 10_000  # held-out scenarios: train.eval_seed's default
    envs: int = 32  # held-out scenarios, one whole episode each (train.final_eval_envs's default)
    device: str = "cpu"
    output_dir: str | None = None  # where evaluation.json goes; null: the Hydra run folder
    # the placement bound (SPEC 8c, uavvlc/learn/evaluation/placement.py): at the steady window's
    # frame starts, the policy's reward beside hovering at the heuristic's targets and the best
    # hover placement a search finds (bound_candidates placements per round, bound_rounds rounds)
    bound: bool = False
    bound_candidates: int = 96
    bound_rounds: int = 8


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
    problems = [f"envs={cfg.envs!r}: allowed an integer >= 1"] if cfg.envs < 1 else []
    problems += [f"seed={cfg.seed!r}: allowed {SEEDS}"] if not 0 <= cfg.seed < MAX_SEED else []
    problems += (
        [f"bound_candidates={cfg.bound_candidates!r}: allowed an integer >= 2"] if cfg.bound_candidates < 2 else []
    )
    problems += [f"bound_rounds={cfg.bound_rounds!r}: allowed an integer >= 1"] if cfg.bound_rounds < 1 else []
    device = device_problem(str(cfg.device))
    problems += [f"device={cfg.device!r}: {device}"] if device else []
    if problems:
        raise ConfigError("invalid evaluate config:\n  " + "\n  ".join(problems))
    spec = str(cfg.policy)
    control = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ControlConfig), cfg.control))
    set_control = [item for item in overrides if item.lstrip("+~").startswith("control")]
    if spec.startswith(CHECKPOINT_PREFIX):
        _, run = load_checkpoint_policy(spec, device=cfg.device)
        if set_control:
            raise ConfigError(f"{set_control}: a checkpoint is evaluated under its own control ({run.control})")
        scenario, control, design = scenario_for(cfg, run.scenario, overrides), run.control, run.design
        changed = [item for item in overrides if item.lstrip("+~").split("=", 1)[0].split(".")[0] == "scenario"]
        source = "checkpoint" if not changed else f"checkpoint, with {' '.join(changed)}"
    else:
        if set_control and spec != "random":
            raise ConfigError(
                f"{set_control}: control.* applies to policy=random (and checkpoints' own); "
                f"policy={spec} decides the whole action"
            )
        scenario, design = ScenarioConfig.from_node(cfg.scenario), None  # a reference: the plain action
        source = "config"
    env = UavVlcEnv(scenario, batch_size=cfg.envs, device=cfg.device, seed=cfg.seed)
    env = with_control(env, control_split(control, scenario), design)
    metrics = evaluate(make_policy(spec, env, seed=cfg.seed), env, cfg.seed)
    bound = None
    if cfg.bound:
        search = BoundSearch(int(cfg.bound_candidates), int(cfg.bound_rounds))
        bound = placement_bound(make_policy(spec, env, seed=cfg.seed), env, scenario, cfg.seed, search)
    result = {
        "policy": spec,
        "seed": int(cfg.seed),
        "envs": int(cfg.envs),
        "frames": scenario.frames_per_episode,
        "decisions_per_scenario": scenario.decisions_per_episode,
        "scenario_source": source,
        "scenario": scenario.to_dict(),
        "control": {"motion": control.motion, "allocation": control.allocation},
        "metrics": metrics,
    }
    if bound is not None:
        result["placement_bound"] = bound
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "evaluation.json").write_text(json.dumps(result, indent=2))
    return result


def format_table(result: dict) -> str:
    s, m = result["scenario"], result["metrics"]
    lines = [
        f"policy={result['policy']}: one whole episode ({result['frames']} frames) on each of {result['envs']} "
        f"held-out scenarios (seed {result['seed']}; F={s['num_uavs']} UAVs, M={s['num_users']} users, scenario "
        f"from {result['scenario_source']}); mean ± sd over the scenarios",
        "| metric | episode mean | steady state (last 10% of frames) |",
        "|---|---|---|",
    ]
    for name in ENV_METRICS:
        episode = f"{m[name]:.4f} ± {m[name + '_sd']:.4f}"
        steady = f"{m['steady_' + name]:.4f} ± {m['steady_' + name + '_sd']:.4f}"
        lines.append(f"| {name} | {episode} | {steady} |")
    if "placement_bound" in result:
        lines += bound_lines(result["placement_bound"])
    return "\n".join(lines)


def bound_lines(bound: dict) -> list[str]:
    """The placement bound's table: team reward of one decision at the steady frames' starts."""
    names = {
        "policy_at_instants": "the policy, where its UAVs are",
        "hover_at_heuristic_targets": "hovering at the heuristic's targets",
        "best_hover": f"the best hover placement found ({bound['candidates']} x {bound['rounds']} search)",
        "best_hover_minus_policy": "best hover placement - the policy",
    }
    lines = [
        "",
        f"placement bound at the first decision of each of the {bound['instants']} steady frames "
        f"(the heuristic allocating the hover placements); mean ± 95% interval over the scenarios",
        "| | team reward |",
        "|---|---|",
    ]
    lines += [f"| {text} | {bound[key]['mean']:+.4f} ± {bound[key]['ci95']:.4f} |" for key, text in names.items()]
    return lines


@hydra.main(version_base=None, config_path=str(CONF_DIR), config_name="evaluate")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    hydra_cfg = HydraConfig.get()
    output_dir = cfg.output_dir or hydra_cfg.runtime.output_dir
    try:
        result = run_evaluation(cfg, output_dir, overrides=list(hydra_cfg.overrides.task))
    except (ConfigError, CheckpointError) as err:  # bad input: one line naming it, no traceback
        run_dir = Path(hydra_cfg.runtime.output_dir)  # and nothing new: Hydra's folder of this attempt goes
        hydra_dir = run_dir / hydra_cfg.output_subdir if hydra_cfg.output_subdir else None
        discard_failed_start(run_dir, hydra_dir, f"{hydra_cfg.job.name}.log")
        raise SystemExit(str(err)) from None
    print(format_table(result))
    print(f"written: {Path(output_dir) / 'evaluation.json'}")


if __name__ == "__main__":
    main()
