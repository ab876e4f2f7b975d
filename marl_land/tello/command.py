"""``marl-land tello``: serve the Tello twin (and run a client command beside it); ``marl-land fly``.

``marl-land tello [EXPERIMENT] [--realtime-factor F] [-- COMMAND ...]`` re-executes itself inside a user +
network namespace (:mod:`marl_land.tello.netns`), serves the experiment's Level II as a Tello at
192.168.10.1 and, with ``-- COMMAND``, runs the command in a namespace beside it (where ``Tello()`` with no
arguments reaches the twin) and stops when it ends, with its exit code. Without a command it serves until
Ctrl-C / SIGTERM and prints how to enter the client's namespace. Either way the flight is recorded as a run
directory (``runs/tello/<experiment>/<timestamp>/`` unless ``--out``), scored like ``marl-land run``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from datetime import datetime
from pathlib import Path
from typing import Any


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``tello`` (and ``fly``) on the CLI's sub-parsers."""
    tello = sub.add_parser(
        "tello",
        help="serve the simulated Level II as a Tello (SDK 2.0 over UDP, H.264 video) to djitellopy code",
        description="Serve the experiment's SDK drone as a DJI Tello at 192.168.10.1 in a network namespace "
        "of its own; with `-- COMMAND`, run COMMAND beside it (Tello() reaches the twin) and stop when it "
        "ends.",
    )
    tello.add_argument(
        "experiment", nargs="?", default="paper", help="experiment name or path (default: paper)"
    )
    _options(tello)
    # The client command is cut off at the first `--` by the CLI before argparse parses the rest
    # (marl_land/cli.py: split_command): argparse's REMAINDER treats `--` differently across Python versions.
    tello.set_defaults(func=cmd_tello, takes_command=True)
    fly = sub.add_parser(
        "fly",
        help="fly a marl_land Level II agent on a Tello (real, or the twin) through djitellopy",
        description="Run an agent file's policy on a Tello: observations from its video frames and state "
        "stream, actions sent as rc commands (takeoff and land as the Tello's own manoeuvres).",
    )
    fly.add_argument("agent", help="agent file (name in agents/ or path), e.g. level2_paper_rule")
    fly.add_argument(
        "--tello", nargs="?", const="192.168.10.1", metavar="HOST",
        help="fly the Tello at HOST (default 192.168.10.1: a real Tello's Wi-Fi, or the twin's namespace)",
    )  # fmt: skip
    fly.add_argument("--world", default="paper_lab", help="the world file the agent's static spec comes from")
    fly.add_argument("--drone", help="the drone of the world it flies (default: the agent's role)")
    fly.add_argument(
        "--experiment", help="take the world and the agent's parameter overrides from this experiment"
    )
    fly.add_argument("--max-time", type=float, default=180.0, help="give up (and land) after this long, s")
    fly.add_argument("--json", action="store_true", help="print the state sequence as JSON")
    fly.set_defaults(func=cmd_fly)


def cmd_fly(args: argparse.Namespace) -> int:
    """``marl-land fly AGENT --tello [HOST]``: exit 0 once landed, 1 if it did not land."""
    if args.tello is None:
        raise ValueError("fly: say which drone: --tello [HOST] (the only backend so far)")
    if not args.max_time > 0:
        raise ValueError(f"--max-time must be positive, got {args.max_time}")
    from marl_land.config import load_agent, load_world

    load_agent(args.agent)  # user errors before the network is touched
    load_world(args.world)
    from marl_land.tello.fly import fly

    result = fly(args.agent, args.tello, args.world, args.drone, args.max_time, args.experiment)
    if args.json:
        print(json.dumps(result))
    return 0 if result["landed"] else 1


def _options(parser: argparse.ArgumentParser) -> None:
    """The options of ``marl-land tello`` (before or after the experiment, before ``--``)."""
    parser.add_argument(
        "--realtime-factor", type=float, default=1.0, help="simulated seconds per wall second (default 1.0)"
    )
    parser.add_argument(
        "--clock", choices=("wall", "sim"), default="wall",
        help="wall: the twin answers on real time, as a Tello (default); sim: a Python client's time "
        "follows the simulation's, so a loaded machine slows the client with the world (tests, CI)",
    )  # fmt: skip
    parser.add_argument("--drone", help="the drone the SDK flies (default: the experiment's compared drone)")
    parser.add_argument("--seed", type=int, help="the flight's seed (default: the experiment's)")
    parser.add_argument("--max-time", type=float, help="stop after this much simulated time, s")
    parser.add_argument("--out", help="run directory (default: runs/tello/<experiment>/<timestamp>/)")
    parser.add_argument("--no-video", action="store_true", help="do not record the run's MP4")
    parser.add_argument("--json", action="store_true", help="print the flight's metrics as JSON")


def _resolve(experiment: str) -> Any:
    from marl_land.config import load_experiment
    from marl_land.runner.experiment import resolve

    spec, path = load_experiment(experiment)
    return resolve(spec, path)


def cmd_tello(args: argparse.Namespace) -> int:
    """``marl-land tello``; see the module docstring. User errors raise ``ValueError`` (exit 2)."""
    from marl_land.tello import netns

    client = args.client
    if client == []:
        raise ValueError("tello: nothing after `--` (give the command to run beside the twin)")
    client = client or []
    if not (args.realtime_factor > 0 and args.realtime_factor < float("inf")):
        raise ValueError(f"--realtime-factor must be a positive number, got {args.realtime_factor}")
    if args.max_time is not None and not args.max_time > 0:
        raise ValueError(f"--max-time must be positive, got {args.max_time}")
    resolved = _resolve(args.experiment)
    drone = args.drone or resolved.spec.compared[0]
    if drone not in resolved.world.drones:
        raise ValueError(
            f"--drone: no drone {drone!r} in world {resolved.world.name} ({resolved.world.names})"
        )
    if not netns.in_twin_namespace():
        netns.check_available()
        sys.stdout.flush()
        sys.stderr.flush()
        netns.reexec_in_namespace(sys.argv[1:])
    return _serve(args, resolved, drone, client)


def _serve(args: argparse.Namespace, resolved: Any, drone: str, client: list[str]) -> int:
    import subprocess

    from marl_land.tello import netns
    from marl_land.tello.twin import COMMAND_PORT, STATE_PORT, TelloTwin
    from marl_land.tello.video import VIDEO_PORT

    netns.setup_twin_side()
    twin = TelloTwin(
        resolved,
        drone=drone,
        realtime_factor=args.realtime_factor,
        seed=args.seed,
        max_time=args.max_time,
        video=not args.no_video,
        clock=args.clock,
    )
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = Path(args.out) if args.out else Path("runs") / "tello" / resolved.spec.name / stamp
    proc: subprocess.Popen | None = None
    result: dict[str, int] = {}

    def stop(signum: int, frame: object) -> None:
        result["signal"] = signum
        twin.stop()
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGTERM)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    holder = client or [sys.executable, "-c", "import signal; signal.pause()"]

    def start_client() -> None:
        nonlocal proc
        twin.ready.wait()
        if twin._stop.is_set():
            return
        proc = netns.start_client(holder, env=twin.client_env())
        print(
            f"marl-land tello: {drone} of {resolved.spec.name} is a Tello at {netns.TWIN_IP} (commands UDP "
            f"{COMMAND_PORT}; state to the client's {STATE_PORT}, video to its {VIDEO_PORT}); client "
            f"namespace {netns.CLIENT_IP}; real-time factor {args.realtime_factor:g}; clock {args.clock}; "
            f"run directory {run_dir}",
            file=sys.stderr,
            flush=True,
        )
        if not client:
            print(
                "marl-land tello: no command given; run clients with: nsenter --target "
                f"{proc.pid} --user --net --preserve-credentials -- COMMAND "
                f"(e.g. {sys.executable} my_script.py; Ctrl-C stops the twin)",
                file=sys.stderr,
                flush=True,
            )
        result["rc"] = proc.wait()
        twin.stop()

    watcher = threading.Thread(target=start_client, name="tello-client", daemon=True)
    watcher.start()
    try:
        flight = twin.run(run_dir)
    finally:
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
        watcher.join(timeout=5.0)
    m = flight.metrics
    if args.json:
        from marl_land.runner.rundir import jsonable

        print(json.dumps(jsonable(m), sort_keys=True))
    else:
        key = drone.replace("_", "")
        print(
            f"marl-land tello: {flight.sim_time:.1f} s simulated in {flight.wall_time:.1f} s "
            f"(real-time factor {m['realtime_factor']}), {flight.state_packets} state packets, "
            f"{flight.video_frames} video frames; {drone}: landed {m[f'{key}_landed']}, on target "
            f"{m[f'{key}_on_target']}, crashed {m[f'{key}_crashed']}; success {m['success']}; {run_dir}"
        )
    if "signal" in result:
        return 130  # stopped by Ctrl-C / SIGTERM: the flight is recorded all the same
    if client:
        return int(result.get("rc", 1))
    return 0
