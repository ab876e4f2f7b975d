"""``marl-land baseline {train,eval,decide-diag,watch-diag,eval-summary}``: the learned Level II baseline
(PPO on the emulated env), its evaluation and the model card's diagnoses
(:mod:`marl_land.baseline.diagnostics`)."""

from __future__ import annotations

import argparse
import json
from typing import Any


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``baseline`` (``train``, ``eval`` and the diagnoses) on the CLI's sub-parsers."""
    base = sub.add_parser("baseline", help="the learned Level II baseline: PPO training and evaluation")
    bsub = base.add_subparsers(dest="baseline_command", required=True, metavar="ACTION")
    tr = bsub.add_parser(
        "train",
        help="train PPO (SB3) on the emulated Level II env (checkpoints, eval, CSV logs)",
        description="Train the learned Level II policy with PPO on the emulated training env "
        "(marl_land.baseline.emulated). Logs are CSV (TensorBoard too if it is installed).",
    )
    tr.add_argument(
        "--config",
        help="training config (a name in training/, e.g. level2_ppo_no_box_train, or a path) or agent file "
        "(default: training/level2_ppo_train.yaml)",
    )
    tr.add_argument("--timesteps", type=int, help="override total_timesteps")
    tr.add_argument("--time-limit", type=float, help="override time_limit_s (wall-clock cap, s)")
    tr.add_argument("--out-dir", help="override out_dir")
    tr.add_argument("--seed", type=int, help="override seed")
    tr.add_argument("--json", action="store_true", help="print the training figures as JSON")
    tr.set_defaults(func=_cmd_train)
    ev = bsub.add_parser(
        "eval",
        help="fly the trained policy in the emulated env: success / collision / premature rates",
        description="Evaluate the learned policy in the emulated env (the real, rendered evaluation is "
        "`marl-land run` with agents/level2_ppo.yaml).",
    )
    ev.add_argument("--agent", default="level2_ppo", help="agent file (name or path; default level2_ppo)")
    ev.add_argument(
        "--config",
        help="a training config (name or path): fly the agent as it trained it (its agent_params, "
        "scenario, level1_stress and max_time; the model: its model_out) instead of --agent",
    )
    ev.add_argument(
        "--scenario-config",
        help="a training config (name or path) whose scenario, level1_stress and max_time to fly under "
        "instead (the agent and model still come from --config or --agent): a scenario not trained on",
    )
    ev.add_argument("--model", help="SB3 zip (default: the agent file's params.model)")
    ev.add_argument("--episodes", type=int, default=20)
    ev.add_argument("--seed", type=int, default=50_000, help="episode i uses seed + i")
    ev.add_argument("--per-episode", action="store_true", help="include each episode's outcome")
    ev.add_argument("--json", action="store_true", help="print the figures as JSON")
    ev.set_defaults(func=_cmd_eval)
    dd = bsub.add_parser(
        "decide-diag",
        help="the learned decision's chance to commit around Level I's touch-down, in the emulated env",
        description="Fly the model of a training config (its draws, seeded per episode as baseline eval) and "
        "print, per episode, Level I's touch-down and the decision, then the network's mean action and its "
        "chance to commit per decision, binned by the time since Level I's touch-down.",
    )
    dd.add_argument("--config", required=True, help="the learned decision's training config (name or path)")
    dd.add_argument("--episodes", type=int, default=8, help="episodes, seeds 50000 on (default: 8)")
    dd.set_defaults(func=_cmd_decide_diag)
    wd = bsub.add_parser(
        "watch-diag",
        help="how much of Level I a learned lander's input showed, per emulated episode",
        description="Fly the model of a training config deterministically under a scenario config's episodes "
        "and print, per episode, its decisions, those with a box, whether Level I was seen at rest, the "
        "largest rest_s and jump_max and both touch-downs (the second feature set's inputs).",
    )
    wd.add_argument("--config", required=True, help="the training config of the model (name or path)")
    wd.add_argument(
        "--scenario-config", required=True, help="the training config whose episodes to fly (name or path)"
    )
    wd.add_argument("--episodes", type=int, default=6, help="episodes, seeds 50000 on (default: 6)")
    wd.set_defaults(func=_cmd_watch_diag)
    es = bsub.add_parser(
        "eval-summary",
        help="summarise files of baseline eval --per-episode --json: counts with Wilson intervals",
        description="One line per file: success, Level II down first, premature decision and contact as "
        "counts with Wilson 95 % intervals, on target, never landed, Level II's mean touch-down, the "
        "decision's latency after Level I's touch-down and the landing-time slope.",
    )
    es.add_argument(
        "files", nargs="+", metavar="EVAL_JSON", help="outputs of baseline eval --per-episode --json"
    )
    es.set_defaults(func=_cmd_eval_summary)


def _cmd_train(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from marl_land.baseline.train import PPOTrainConfig, load_train_config, train
    from marl_land.config import format_error

    config, path = load_train_config(args.config)
    updates: dict[str, Any] = {
        k: v
        for k, v in {
            "total_timesteps": args.timesteps,
            "time_limit_s": args.time_limit,
            "out_dir": args.out_dir,
            "seed": args.seed,
        }.items()
        if v is not None
    }
    if updates:
        try:
            config = PPOTrainConfig.model_validate({**config.model_dump(), **updates})
        except ValidationError as err:
            raise ValueError(format_error("command line", err)) from None
    figures = train(config, progress=not args.json)
    if args.json:
        print(json.dumps(figures))
    else:
        print(
            f"trained {figures['timesteps']} steps in {figures['wall_time_s']} s "
            f"({figures['steps_per_s']} steps/s); model: {figures['model']} ({figures['chosen']}); "
            f"logs: {config.out_dir} (from {path})"
        )
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from marl_land.baseline.train import evaluate, load_train_config, training_agent

    if args.episodes < 1:
        raise ValueError(f"--episodes: expected a positive integer, got {args.episodes}")
    flight: dict[str, Any] = {}
    if args.config is None:
        agent: Any = args.agent
        model = None
    else:
        config, _ = load_train_config(args.config)
        agent, model = training_agent(config)
        flight = _flight(config)
    if args.scenario_config is not None:
        flight = _flight(load_train_config(args.scenario_config)[0])
    out = evaluate(model=args.model or model, agent=agent, episodes=args.episodes, seed=args.seed, **flight)
    # Which episodes these were: the training config flown under (None: the emulated env's defaults).
    out["flown_under"] = args.scenario_config or args.config
    if not args.per_episode:
        out.pop("per_episode")
    if args.json:
        print(json.dumps(out))
    else:
        for key, value in out.items():
            if key != "per_episode":
                print(f"{key:24s} {value}")
    return 0


def _cmd_decide_diag(args: argparse.Namespace) -> int:
    from marl_land.baseline.diagnostics import decide_diag

    print("\n".join(decide_diag(args.config, args.episodes)))
    return 0


def _cmd_watch_diag(args: argparse.Namespace) -> int:
    from marl_land.baseline.diagnostics import watch_diag

    print("\n".join(watch_diag(args.config, args.scenario_config, args.episodes)))
    return 0


def _cmd_eval_summary(args: argparse.Namespace) -> int:
    from marl_land.baseline.diagnostics import eval_summary

    print("\n".join(eval_summary(args.files)))
    return 0


def _flight(config: Any) -> dict[str, Any]:
    """A training config's episodes: its max_time, scenario and Level I stress, as evaluate() takes them."""
    from marl_land.baseline.train import training_scenario

    return {
        "max_time": config.max_time,
        "scenario": training_scenario(config),
        "level1_stress": config.level1_stress,
    }
