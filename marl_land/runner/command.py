"""``marl-land run``, ``compare`` and ``replay``: experiment files in, run directories out, CI exit codes.

Exit codes: 0 done (and every expectation holds), 1 an expectation failed or an episode failed to fly (an
exception or a dead worker: recorded, the run went on; ``--resume RUN_DIR --retry-failed`` flies those
again), 2 a usage or file error (a run directory locked by a live run included), 130 interrupted
(finished episodes are kept; ``--resume`` finishes the rest).

Options also read from the environment when not given (so CI jobs can set them once):
``MARL_LAND_WORKERS``, ``MARL_LAND_EPISODES``, ``MARL_LAND_SEED``, ``MARL_LAND_OUT``, ``MARL_LAND_JUNIT``,
``MARL_LAND_CHECK=1``, ``MARL_LAND_NO_VIDEO=1``, ``MARL_LAND_EXPECT`` (rules separated by ``;``),
``MARL_LAND_BACKEND`` (``local`` or ``ray``), ``MARL_LAND_RAY_ADDRESS`` (used only with the ``ray`` backend),
``MARL_LAND_POLICY`` (policy names separated by ``,`` or ``;``; read only when no ``--policy`` is given).
``--workers`` and ``MARL_LAND_WORKERS`` unset (or empty) both mean the default: the cores this process may
use, at most the number of episodes to run (:func:`marl_land.runner.workers.worker_count`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from marl_land.config import ExperimentSpec

BACKENDS = ("local", "ray")  # marl_land.runner.run.BACKENDS, not imported: --help stays light


def _run_arguments(run: argparse.ArgumentParser) -> None:
    run.add_argument("experiment", nargs="?", help="experiment name (marl-land experiments) or path")
    run.add_argument("--episodes", type=int, help="override the file's number of episodes")
    run.add_argument("--seed", type=int, help="override the file's base seed (episode i uses seed + i)")
    run.add_argument(
        "--workers", type=int,
        help="episodes flown at once, one single-threaded process each (1: in this process); default: the "
        "cores this process may use, at most the episodes to run. With --backend ray and no --address: "
        "the CPUs of the local Ray instance (same default)",
    )  # fmt: skip
    run.add_argument(
        "--backend", choices=BACKENDS,
        help="local: this machine's processes (default); ray: one Ray task per episode on a cluster or a "
        'local Ray instance (pip install -e ".[ray]")',
    )  # fmt: skip
    run.add_argument(
        "--address", metavar="ADDR",
        help="with --backend ray: the cluster's head ('auto', HOST:PORT, ray://HOST:PORT); "
        "default: start a local Ray instance for the run",
    )  # fmt: skip
    run.add_argument(
        "--policy", action="append", metavar="NAME",
        help="fly only this policy of the experiment (repeatable): the stem of the compared drone's agent "
        "file, e.g. level2_tracking; the run's config.yaml records only the policies flown, so --resume "
        "needs no --policy (and refuses one)",
    )  # fmt: skip
    run.add_argument(
        "--sensors", choices=("world", "ideal", "documented"),
        help="the sensor errors of every episode, over the file's scenario.sensors: world (as each "
        "drone's sensors block says), ideal (none) or documented (every model at its documented values); "
        "recorded in the run's config.yaml",
    )  # fmt: skip
    run.add_argument("--out", help="run directory (default: runs/<experiment>/<timestamp>/)")
    run.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="finish an interrupted run in RUN_DIR (with --episodes N: grow it to N)",
    )
    run.add_argument(
        "--retry-failed", action="store_true",
        help="with --resume: fly the run's failed episodes (exception, dead worker) again",
    )  # fmt: skip
    run.add_argument(
        "--allow-mixed", action="store_true",
        help="with --resume: resume even when this code, renderer or library set differs from the run's "
        "(refused otherwise); config.yaml and every episode line record which flew what",
    )  # fmt: skip
    run.add_argument("--no-video", action="store_true", help="skip the MP4 of episode 0")
    run.add_argument("--check", action="store_true", help="check the expectations; exit 1 if one fails")
    run.add_argument(
        "--expect", action="append", default=[], metavar="RULE",
        help="add an expectation, e.g. 'collision_rate<=0' or 'level2_tracking:premature_rate==0'",
    )  # fmt: skip
    run.add_argument("--junit", metavar="PATH", help="write a JUnit XML report of expectations and failures")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``run``, ``compare``, ``replay`` and ``table`` on the CLI's sub-parsers."""
    run = sub.add_parser(
        "run",
        help="run an experiment (episodes -> episodes.jsonl, summary, plots, video)",
        description="Run the episodes of an experiment file through the PettingZoo parallel API. "
        "Options not given are read from MARL_LAND_* environment variables (see the docs).",
    )
    _run_arguments(run)
    run.set_defaults(func=cmd_run, compare=False)
    cmp = sub.add_parser(
        "compare",
        help="run an experiment with several Level II policies and compare them (plots, reading)",
        description="Like run, plus a bar/box plot per metric and a written reading in summary.md.",
    )
    _run_arguments(cmp)
    cmp.set_defaults(func=cmd_run, compare=True)

    rep = sub.add_parser(
        "replay",
        help="re-run one recorded episode of a run (same config and seed) with video and plots",
    )
    rep.add_argument("run_dir", help="a run directory (holds config.yaml and episodes.jsonl)")
    rep.add_argument("--episode", type=int, required=True, help="episode index (episodes.jsonl 'episode')")
    rep.add_argument("--variant", help="variant or Level II agent name (default: the run's first)")
    rep.add_argument("--out", help="output directory (default: RUN_DIR/replay/<variant>__<episode>/)")
    rep.add_argument("--json", action="store_true")
    rep.set_defaults(func=cmd_replay)

    from marl_land.runner.table import ACROSS, FORMATS
    from marl_land.runner.table_columns import PRESETS

    tab = sub.add_parser(
        "table",
        help="print the comparison table of run directories (Markdown, CSV or JSON), or their clock bound",
        description="The comparison table of the episodes of one or more run directories (merged by seed; "
        "a folder of run directories stands for its runs): one row per policy, sweep cell, run or seed range "
        "(or a combination); rates with Wilson 95 % intervals. results/index.yaml names the call behind "
        "each table of the docs.",
    )
    tab.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run directories (e.g. under results/)")
    tab.add_argument(
        "--columns", default="compare", metavar="PRESET|NAMES",
        help=f"a preset ({', '.join(PRESETS)}; default compare: compare_level2's columns, stress: the "
        "Under-stress tables', faults, sensors, three_drones: those pages' tables) or column names joined "
        "by commas (marl_land.runner.table_columns.COLUMNS)",
    )  # fmt: skip
    tab.add_argument(
        "--by", default="policy", metavar="GROUP",
        help="rows: policy (default), cell (a sweep's cells), run (each run directory apart) or seeds:N "
        "(ranges of N seeds), or several joined by commas (policy,cell)",
    )  # fmt: skip
    tab.add_argument(
        "--across", choices=list(ACROSS),
        help="one column group per policy, cell or run, each the preset's figures joined by ' · '",
    )  # fmt: skip
    tab.add_argument(
        "--policy", action="append", default=[], metavar="NAME",
        help="only this policy (repeatable): the rows (or column groups) in the order given",
    )  # fmt: skip
    tab.add_argument(
        "--sensors", choices=["world", "ideal", "documented"],
        help="only the episodes flown with this sensor setting",
    )  # fmt: skip
    tab.add_argument("--format", choices=list(FORMATS), default="markdown")
    tab.add_argument(
        "--clock-bound", action="store_true",
        help="print instead what a Level II that commits at a fixed time would do on these runs' seeds "
        "(Level I's touch-downs against the learned deciders' flights after their decisions; "
        "marl_land.runner.clock_bound): markdown or json",
    )  # fmt: skip
    tab.set_defaults(func=cmd_table)


def table_text(args: argparse.Namespace) -> tuple[str, list[str]]:
    """What ``marl-land table`` prints for its parsed ``args``: the table (or the clock bound), and the notes
    on what was left out (failed episodes)."""
    runs = [Path(r) for r in args.runs]
    if args.clock_bound:
        from marl_land.runner.clock_bound import clock_bound, render_clock_bound

        if args.format == "csv":
            raise ValueError("table: --clock-bound prints markdown or json, not csv")
        return render_clock_bound(clock_bound(runs), args.format), []
    from marl_land.runner.table import make_table, render

    table = make_table(runs, args.columns, args.by, args.sensors, args.policy, args.across)
    return render(table, args.format), table.notes


def cmd_table(args: argparse.Namespace) -> int:
    """``marl-land table``: the table on stdout, what was left out on stderr."""
    text, notes = table_text(args)
    sys.stdout.write(text)
    for note in notes:
        print(note, file=sys.stderr)
    return 0


def _env_int(name: str, minimum: int) -> int | None:
    raw = os.environ.get(name)
    if raw is None or raw == "":
        return None
    try:
        value = int(raw)
    except ValueError:
        value = minimum - 1
    if value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {raw!r}")
    return value


def _env_flag(name: str) -> bool:
    raw = os.environ.get(name, "").strip().lower()
    if raw in ("", "0", "false", "no"):
        return False
    if raw in ("1", "true", "yes"):
        return True
    raise ValueError(f"{name}: expected 1/0 (true/false), got {raw!r}")


def _from_env(args: argparse.Namespace) -> None:
    """Fill options not given on the command line from ``MARL_LAND_*``."""
    if args.workers is None:
        args.workers = _env_int("MARL_LAND_WORKERS", 1)  # still None: run_experiment's default
    if args.backend is None:
        raw = os.environ.get("MARL_LAND_BACKEND", "").strip().lower()
        if raw and raw not in BACKENDS:
            raise ValueError(f"MARL_LAND_BACKEND: expected one of {', '.join(BACKENDS)}, got {raw!r}")
        args.backend = raw or "local"
    if args.address is None and args.backend == "ray":
        # Only for ray: a CI job may export the address once for all its runs, local ones included.
        args.address = os.environ.get("MARL_LAND_RAY_ADDRESS") or None
    if args.episodes is None:
        args.episodes = _env_int("MARL_LAND_EPISODES", 1)
    if args.seed is None:
        args.seed = _env_int("MARL_LAND_SEED", 0)
    args.out = args.out or os.environ.get("MARL_LAND_OUT") or None
    args.junit = args.junit or os.environ.get("MARL_LAND_JUNIT") or None
    args.check = args.check or _env_flag("MARL_LAND_CHECK")
    args.no_video = args.no_video or _env_flag("MARL_LAND_NO_VIDEO")
    extra = [r for r in os.environ.get("MARL_LAND_EXPECT", "").split(";") if r.strip()]
    args.expect = [*args.expect, *extra]
    args.policy_source = "--policy"
    if args.policy is None:
        raw = os.environ.get("MARL_LAND_POLICY", "").replace(";", ",")
        args.policy = [n.strip() for n in raw.split(",") if n.strip()] or None
        args.policy_source = "MARL_LAND_POLICY"


def policy_names(spec: ExperimentSpec) -> list[str]:
    """The name of each policy of ``spec``, in order: the stem of its compared drone's agent file (what
    :class:`marl_land.runner.experiment.Variant` ``.policy`` carries)."""
    return [Path(files[spec.compared[0]]).stem for files in spec.policies()]


def select_policies(spec: ExperimentSpec, names: list[str], option: str = "--policy") -> ExperimentSpec:
    """``spec`` flying only the policies ``names``: every list of agent files keeps the positions of those
    policies (in the experiment's order), and the ``expect:`` block drops what it says only of the others.

    Raises:
        ValueError: one line naming ``option`` and the experiment's policies, for a name it does not fly.
    """
    from marl_land.config import ExperimentSpec

    listed = policy_names(spec)
    unknown = [n for n in dict.fromkeys(names) if n not in listed]
    if unknown:
        raise ValueError(
            f"{option}: experiment {spec.name} has no policy {', '.join(map(repr, unknown))} "
            f"(its policies: {', '.join(dict.fromkeys(listed))})"
        )
    keep = [k for k, name in enumerate(listed) if name in names]
    agents = {d: [a[k] for k in keep] if isinstance(a, list) else a for d, a in spec.agents.items()}
    dropped = set(listed) - set(names)
    # A policy's own expectations are keyed by its name or by one of its variants' (``name[param=v]``).
    expect = {k: v for k, v in spec.expect.items() if k.partition("[")[0] not in dropped}
    return ExperimentSpec.model_validate({**spec.model_dump(), "agents": agents, "expect": expect})


def with_sensors(spec: ExperimentSpec, setting: str) -> ExperimentSpec:
    """``spec`` with every episode's sensor errors set to ``setting`` (its scenario's ``sensors``).

    Raises:
        ValueError: one line, when the experiment sweeps ``scenario.sensors`` (its cells set them).
    """
    from marl_land.config import SENSORS_SWEEP

    if SENSORS_SWEEP in spec.sweep:
        raise ValueError(f"--sensors: experiment {spec.name} sweeps {SENSORS_SWEEP} (each cell sets them)")
    scenario = spec.scenario.model_copy(update={"sensors": setting})
    return spec.model_copy(update={"scenario": scenario})


def _overrides(args: argparse.Namespace) -> dict[str, object]:
    out: dict[str, object] = {}
    if args.episodes is not None:
        out["episodes"] = args.episodes
    if args.seed is not None:
        out["seed"] = args.seed
    if args.no_video:
        out["video"] = False
    return out


def cmd_run(args: argparse.Namespace) -> int:
    from marl_land.config import ExperimentSpec, format_error, load_experiment
    from marl_land.runner import expect as ex
    from marl_land.runner.experiment import resolve
    from marl_land.runner.run import run_experiment
    from marl_land.runner.workers import check_workers

    _from_env(args)
    if args.workers is not None:
        check_workers(args.workers)  # before any file is read or Ray imported
    if args.address and args.backend != "ray":
        raise ValueError("--address: a Ray cluster's address, only with --backend ray")
    if args.backend == "ray":
        from marl_land.runner.ray_backend import import_ray

        import_ray()  # Ray missing: one error line before any file is read or written
    rules = [ex.parse_rule(r) for r in args.expect]
    if args.retry_failed and not args.resume:
        raise ValueError("--retry-failed: only with --resume RUN_DIR (it flies a run's failed episodes)")
    if args.allow_mixed and not args.resume:
        raise ValueError("--allow-mixed: only with --resume RUN_DIR (a new run has one provenance)")
    if args.resume:
        if args.policy:
            hint = "the run's config.yaml records the policies it flies"
            raise ValueError(f"{args.policy_source}: not with --resume RUN_DIR ({hint})")
        if args.experiment or args.seed is not None or args.sensors:
            raise ValueError(
                "--resume RUN_DIR takes no experiment, --seed or --sensors (--episodes N extends the run)"
            )
        run_dir = Path(args.resume)
        resolved = None
    else:
        if not args.experiment:
            raise ValueError("run: name an experiment (marl-land experiments lists them) or --resume RUN_DIR")
        spec, path = load_experiment(args.experiment)
        updates = _overrides(args)
        if updates:
            from pydantic import ValidationError

            try:
                spec = ExperimentSpec.model_validate({**spec.model_dump(), **updates})
            except ValidationError as err:
                raise ValueError(format_error("command line", err)) from None
        if args.sensors:
            spec = with_sensors(spec, args.sensors)
        if args.policy:
            spec = select_policies(spec, args.policy, args.policy_source)
        resolved = resolve(spec, path)
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        run_dir = Path(args.out) if args.out else Path("runs") / spec.name / stamp
    try:
        summary = run_experiment(
            resolved,
            run_dir,
            workers=args.workers,
            resume=bool(args.resume),
            progress=not args.json,
            backend=args.backend,
            address=args.address,
            extend_to=args.episodes if args.resume else None,
            retry_failed=args.retry_failed,
            command=_verb(args),
            allow_mixed=args.allow_mixed,
        )
    except KeyboardInterrupt as exc:
        hint = f"finish with: marl-land {_verb(args)} --resume {run_dir}"
        print(f"marl-land: interrupted: {exc}; {hint}", file=sys.stderr)
        return 130
    if args.compare:
        from marl_land.runner.compare import write_comparison
        from marl_land.runner.rundir import read_episodes

        write_comparison(run_dir, summary, read_episodes(run_dir))
    return _report(args, summary, run_dir, rules)


def _verb(args: argparse.Namespace) -> str:
    """The sub-command to name in a hint: ``compare`` resumes with its plots and reading, ``run`` without."""
    return "compare" if args.compare else "run"


def _report(args: argparse.Namespace, summary: dict[str, Any], run_dir: Path, rules: list[Any]) -> int:
    from marl_land.runner import expect as ex
    from marl_land.runner.rundir import read_config, read_episodes

    stored = read_config(run_dir)
    assert stored is not None  # run_experiment wrote it
    expectations = ex.parse_block(stored["experiment"].get("expect") or {}) + rules
    if args.check and not expectations:
        raise ValueError("--check: the experiment has no expect: block and no --expect was given")
    outcomes = ex.check(expectations, summary["policies"]) if expectations else []
    if outcomes:
        summary["expectations"] = [
            {"policy": o.policy, "expectation": str(o.expectation), "actual": o.actual, "passed": o.passed}
            for o in outcomes
        ]
        summary["passed"] = all(o.passed for o in outcomes)
    if args.junit:
        from marl_land.runner.junit import write_junit

        write_junit(Path(args.junit), summary["experiment"], outcomes, read_episodes(run_dir), run_dir)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        failed = summary["failed"]
        print(
            f"{summary['experiment']}: {summary['episodes']} episodes"
            + (f", {len(failed)} FAILED" if failed else "")
            + f"; outputs in {run_dir}"
        )
        for name, row in summary["policies"].items():
            print(
                f"  {name}: success {row['success_rate']} collision {row['collision_rate']} "
                f"premature {row['premature_rate']} min separation {row['min_separation_m']} m "
                f"decision latency {row['decision_latency_s']} s"
                + (f" ({row['failed_episodes']} failed)" if row["failed_episodes"] else "")
            )
        for e in failed:
            print(
                f"  FAILED {e['variant']} episode {e['episode']} (seed {e['seed']}): {e['error_type']}: "
                f"{e['error']} (traceback: {run_dir / e['traceback']})"
            )
        if failed:
            print(f"  fly them again: marl-land {_verb(args)} --resume {run_dir} --retry-failed")
        print(f"  report: {run_dir / 'summary.md'}")
        if outcomes:
            print(ex.table(outcomes))
        if args.junit:
            print(f"  junit: {args.junit}")
    return 0 if all(o.passed for o in outcomes) and not summary["failed"] else 1


def cmd_replay(args: argparse.Namespace) -> int:
    from marl_land.runner.replay import replay

    result = replay(Path(args.run_dir), args.episode, args.variant, Path(args.out) if args.out else None)
    if args.json:
        print(json.dumps(result, indent=2, default=str))
    else:
        m = result["metrics"]
        print(f"replayed {result['variant']} episode {result['episode']} (seed {result['seed']}): outputs "
              f"in {result['output_dir']}")  # fmt: skip
        if result["failed"]:
            trace = Path(result["output_dir"]) / "traceback.txt"
            print(f"  FAILED {result['error_type']}: {result['error']} (traceback: {trace})")
        else:
            latency = m["decision_latency_s"]
            print(f"  success {m['success']} contact {m['contact']} decision latency {latency} s")
        if result["same_provenance"] is False:
            why = "; ".join(result["provenance_differences"]) or "another provenance"
            print(f"  note: flown by other code than the recorded episode ({why})")
        if not result["recorded"]:
            print("  (no recorded line for this episode to compare with)")
        elif result["matches"] and result["recorded_failed"]:
            print("  it fails as recorded (the same exception type)")
        elif result["matches"]:
            print("  metrics match the recorded episode")
        elif result["recorded_failed"]:
            print("  it was recorded as FAILED; now: " + ("a different exception" if result["failed"] else
                  "it flies"))  # fmt: skip
        else:
            print(f"  metrics DIFFER from the recorded episode: {', '.join(result['differences'])}")
    return 0 if (result["matches"] or not result["recorded"]) and not result["failed"] else 1
