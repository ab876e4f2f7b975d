"""The Tello twin end to end: unmodified djitellopy code in its own network namespace flies the simulated
Level II (``marl-land tello ... --clock sim -- python THIS_FILE client ...``).

Every session runs on the twin's simulated clock (``--clock sim``, :mod:`marl_land.tello.clock`): the client's
time follows the world's, so a loaded machine slows the client with the twin and the assertions hold on any
machine (none of these tests skips for load).

Each session is one ``marl-land tello`` subprocess; this file is also the client it runs (``python
tests/tello/test_tello_twin.py client SCENARIO OUT.json``), which records what djitellopy saw. The ground
truth comes from the run directory the twin writes: ``tello/commands.jsonl`` (the true pose when each
command arrived and when it was answered), the trajectory and the metrics. Traffic goes only to addresses
inside the namespaces the twin makes (192.168.10.0/24).
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
FUZZ_DATAGRAMS = 3000
SESSION_TIMEOUT_S = 900.0
"""Wall-clock limit of one session: generous, since a loaded machine slows the twin (and its client) down."""


def _namespaces_work() -> bool:
    if shutil.which("unshare") is None:
        return False
    return subprocess.run(["unshare", "-rn", "true"], capture_output=True).returncode == 0


needs_netns = pytest.mark.skipif(not _namespaces_work(), reason="unprivileged network namespaces unavailable")


def _session(tmp: Path, scenario: str, *options: str) -> tuple[dict, Path, str]:
    """Run one twin session (simulated clock) with this file as its client; returns (client results, run
    dir, stderr)."""
    out, run_dir = tmp / f"{scenario}.json", tmp / f"run_{scenario}"
    cmd = [
        sys.executable, "-m", "marl_land.cli", "tello", "paper", "--no-video", "--clock", "sim",
        "--out", str(run_dir), *options,
        "--", sys.executable, str(Path(__file__).resolve()), "client", scenario, str(out),
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=SESSION_TIMEOUT_S, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(out.read_text()), run_dir, proc.stderr


def _commands(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "tello" / "commands.jsonl").read_text().splitlines()]


def _answered(rows: list[dict], text: str) -> tuple[dict, dict]:
    """The log rows of command ``text``'s arrival and of the reply that followed it."""
    i = next(k for k, r in enumerate(rows) if r.get("command") == text)
    return rows[i], next(r for r in rows[i + 1 :] if "reply" in r)


def _metrics(run_dir: Path) -> dict:
    return json.loads((run_dir / "episodes.jsonl").read_text().splitlines()[-1])


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    if not _namespaces_work():
        pytest.skip("unprivileged network namespaces unavailable")
    pytest.importorskip("djitellopy")
    return _session(tmp_path_factory.mktemp("tello"), "flight")


@pytest.mark.slow
@needs_netns
def test_client_namespace_holds_only_loopback_and_its_veth(flight):
    result, _, stderr = flight
    assert sorted(result["interfaces"]) == ["client0", "lo"]
    assert "192.168.10.1" in stderr  # it says where it serves


@pytest.mark.slow
@needs_netns
def test_connect_battery_and_reads(flight):
    result, _, _ = flight
    assert 90 <= result["battery"] <= 100
    assert result["reads"] == {"sdk?": "20", "speed?": 50, "wifi?": "90"}
    assert result["bad"]["bogus"].startswith("error")
    assert result["bad"]["forward 10"].startswith("error")
    assert result["bad"]["cw 400"].startswith("error")


@pytest.mark.slow
@needs_netns
def test_streamon_decodes_720p_frames_of_the_simulated_camera(flight):
    result, run_dir, _ = flight
    assert result["frame_shape"] == [720, 960, 3]
    assert result["frame_std"] > 10.0  # a rendered scene, not a flat or placeholder frame
    rows = np.array(
        [[float(v) for v in r.split(",")] for r in (run_dir / "tello/video.csv").read_text().split()[1:]]
    )
    index, stamps = rows[:, 0], rows[:, 1]
    # 30 fps of simulated time (frames fall on the 48 Hz control ticks: 1/48 and 2/48 s apart) ...
    per_frame = (stamps[-1] - stamps[0]) / (index[-1] - index[0])
    assert len(stamps) > 100 and per_frame == pytest.approx(1 / 30, rel=0.01)
    # ... and, on the simulated clock, every one of them sent (the world waits for the encoder)
    assert len(index) == index[-1] - index[0] + 1
    assert _metrics(run_dir)["tello"]["dropped_frames"] == 0


@pytest.mark.slow
@needs_netns
def test_takeoff_and_height_against_ground_truth(flight):
    result, run_dir, _ = flight
    rows = _commands(run_dir)
    _, took_off = _answered(rows, "takeoff")
    assert took_off["reply"] == "ok" and took_off["mode"] == "flying"
    probe, _ = _answered(rows, "battery?")  # sent right after the height was read, hovering
    true_h_cm = (probe["position"][2] - rows[0]["position"][2]) * 100
    assert result["height"] == pytest.approx(true_h_cm, abs=2.0)
    assert 70 <= result["height"] <= 90
    # tof: the downward range from the lowest collider (the drone rests on it at 0)
    assert result["tof"] == pytest.approx(true_h_cm, abs=2.0)


@pytest.mark.slow
@needs_netns
def test_move_forward_50_moves_half_a_metre(flight):
    rows = _commands(_ := flight[1])
    start, done = _answered(rows, "forward 50")
    assert done["reply"] == "ok"
    dx, dy = (done["position"][k] - start["position"][k] for k in (0, 1))
    yaw = start["yaw"]
    assert math.hypot(dx, dy) == pytest.approx(0.50, abs=0.05)
    assert math.cos(yaw) * dx + math.sin(yaw) * dy == pytest.approx(0.50, abs=0.05)  # along the heading


@pytest.mark.slow
@needs_netns
def test_rotate_clockwise_90(flight):
    result, run_dir, _ = flight
    start, done = _answered(_commands(run_dir), "cw 90")
    turned = math.degrees((start["yaw"] - done["yaw"] + math.pi) % (2 * math.pi) - math.pi)  # cw > 0
    assert done["reply"] == "ok" and turned == pytest.approx(90.0, abs=3.0)
    assert result["yaw_after_cw"] == pytest.approx(90, abs=3)


@pytest.mark.slow
@needs_netns
def test_rc_velocities_match_the_simulated_drone(flight):
    result, run_dir, _ = flight
    rows = _commands(run_dir)
    rc = [r for r in rows if r.get("command") == "rc 0 50 0 0"]
    t0, t1 = rc[0]["time"] + 1.0, rc[-1]["time"]
    traj = np.load(next((run_dir / "trajectories").glob("*.npz")))
    window = (traj["t"] >= t0) & (traj["t"] <= t1)
    v = traj["level2_velocity"][window].mean(axis=0)
    yaw = rc[0]["yaw"]
    assert math.cos(yaw) * v[0] + math.sin(yaw) * v[1] == pytest.approx(0.50, abs=0.05)  # 50 cm/s forward
    assert result["vgx"] == pytest.approx(5, abs=1)  # dm/s, as the Tello reports it


@pytest.mark.slow
@needs_netns
def test_fuzzed_datagrams_get_errors_or_are_dropped_and_it_keeps_flying(flight):
    result, run_dir, _ = flight
    fuzz = result["fuzz"]
    assert fuzz["sent"] == FUZZ_DATAGRAMS
    assert fuzz["replies"] == fuzz["expected_replies"] > FUZZ_DATAGRAMS // 2
    assert fuzz["non_error_replies"] == []
    assert result["after_fuzz"] == {"command": True}
    assert 70 <= result["height_after_fuzz"] <= 90  # still hovering where it was
    m = _metrics(run_dir)
    assert m["level2_landed"] and not m["level2_crashed"]  # ...and it landed when told to


@pytest.mark.slow
@needs_netns
def test_land_and_the_run_is_scored(flight):
    _, run_dir, _ = flight
    land, done = _answered(_commands(run_dir), "land")
    assert done["reply"] == "ok" and done["mode"] == "landed"
    m = _metrics(run_dir)
    assert m["level2_landed"] and m["level1_landed"] and m["level1_on_target"]
    assert m["tello"]["clock"] == "sim"
    assert m["tello"]["state_packets"] >= 9 * m["sim_time_s"]  # 10 Hz of the client's (simulated) time
    assert (run_dir / "summary.md").is_file() and (run_dir / "config.yaml").is_file()


@pytest.mark.slow
@needs_netns
def test_emergency_cuts_the_motors_and_is_a_crash(tmp_path):
    pytest.importorskip("djitellopy")
    _, run_dir, _ = _session(tmp_path, "emergency")
    m = _metrics(run_dir)
    assert m["level2_crashed"] and not m["success"]
    assert any(e["type"] == "emergency" for e in m["events"])
    traj = np.load(next((run_dir / "trajectories").glob("*.npz")))
    z = traj["level2_position"][:, 2]
    assert z.max() > 0.6 and z[-1] < 0.1  # it flew, then fell


@pytest.mark.slow
@needs_netns
def test_auto_land_after_15_s_without_a_command(tmp_path):
    pytest.importorskip("djitellopy")
    result, run_dir, _ = _session(tmp_path, "autoland", "--realtime-factor", "2")
    rows = _commands(run_dir)
    assert not any(r.get("command") == "land" for r in rows)
    _, took_off = _answered(rows, "takeoff")
    m = _metrics(run_dir)
    assert m["level2_landed"]
    assert m["level2_landed_at_s"] - took_off["time"] == pytest.approx(15.0 + 2.0, abs=1.5)  # 15 s + descent
    assert result["height_end"] <= 5
    assert m["realtime_factor"] <= 2.0 * 1.02  # paced: never faster than asked (slower on a loaded machine)


PAPER_STATES = ["takeoff", "normal", "waiting", "moving", "landing", "landed"]
"""The paper rule's state sequence in ``marl-land run paper`` (its ``level2_state_s`` keys, in order)."""


@pytest.mark.slow
@needs_netns
# At real time both clients once waited to the end (f(t) never above sigma): they ran the detector on every
# frame of the wait and fell behind the video. The paper's rule now detects only at its samples while it
# waits. Later both waited to the end again, at real-time factor 0.98: samples 1.5 s apart from a late
# sighting split Level I's touch-down into two steps under sigma (in the env, 1 of 13 take-off times
# 0.125 s apart did the same); both clients here sample every 0.5 s against the sample 1.5 s before
# (`sample_period`; the example's SAMPLE_PERIOD), which has no such blind spot. Then both waited to the end
# a third time, first seeing Level I already on its pad: their clocks started once the video had opened
# (djitellopy's get_frame_read() blocks about 2 s while PyAV probes the stream), so Level II took off 2 s
# late in the twin's time. Both now start their clock with the SDK session, as the twin starts its world.
@pytest.mark.parametrize(
    "client",
    [
        ["marl-land", "fly", "level2_paper_rule", "--tello", "--experiment"],
        [sys.executable, str(ROOT / "examples" / "tello_paper_rule.py")],
    ],
    ids=["fly", "example"],
)
def test_the_paper_rule_on_djitellopy_lands_in_its_zone_after_level1(tmp_path, client):
    pytest.importorskip("djitellopy")
    import yaml

    run_dir = tmp_path / "run"
    experiment = yaml.safe_load((ROOT / "experiments" / "paper.yaml").read_text())
    experiment["params"]["level_2"]["sample_period"] = 0.5
    path = tmp_path / "paper.yaml"
    path.write_text(yaml.safe_dump(experiment))
    if client[0] == "marl-land":
        client = [str(Path(sys.executable).with_name("marl-land")), *client[1:], str(path)]
    cmd = [sys.executable, "-m", "marl_land.cli", "tello", str(path), "--no-video", "--clock", "sim"]
    cmd += ["--out", str(run_dir), "--"]
    proc = subprocess.run(
        [*cmd, *client], capture_output=True, text=True, timeout=SESSION_TIMEOUT_S, cwd=ROOT
    )
    m = _metrics(run_dir)
    # On the simulated clock the client's timers follow the world: however loaded the machine, Level II
    # takes off at the experiment's time in the scenario (on the wall clock a twin behind real time made
    # it take off early in simulated time).
    assert proc.returncode == 0, f"real-time factor {m['realtime_factor']}\n{proc.stdout[-2000:]}"
    states = [line.split()[2] for line in proc.stdout.splitlines() if line.strip().split()[1:2] == ["s"]]
    assert states == PAPER_STATES, proc.stdout
    assert m["success"] and m["level2_on_target"] and not m["contact"]
    assert m["level2_landed_at_s"] > m["level1_landed_at_s"]  # it waited for Level I
    # Its clock is the session's: the take-off leaves the experiment's delay after the SDK session began.
    # Not early: on the clock the client counts on (the log's `wall`: here the simulated one), from the
    # session's `command`. Not late: in the twin's time too (a clock started with the video was 1.9 s late).
    rows = _commands(run_dir)
    session, _ = _answered(rows, "command")
    sent, _ = _answered(rows, "takeoff")
    delay = experiment["params"]["level_2"]["takeoff_delay"]
    assert sent["wall"] - session["wall"] > delay - 0.1, (session, sent)
    assert sent["time"] < delay + 0.75, sent


class _ClockTello:
    """A djitellopy ``Tello`` without a network, for ``fly``'s clock: the video takes ``video_s`` to open (as
    PyAV's probe does) and ``takeoff()`` blocks ``climb_s``; every call is logged with its wall time."""

    LOGGER = logging.getLogger("clock-tello")
    video_s, climb_s = 1.0, 1.0

    def __init__(self, host: str) -> None:
        self.log: list[tuple[float, str]] = []
        self.flying = False
        _ClockTello.last = self

    def _note(self, what: str) -> None:
        self.log.append((time.perf_counter(), what))

    def connect(self) -> None:
        self._note("connect")

    def streamon(self) -> None:
        self._note("streamon")

    def get_frame_read(self):
        time.sleep(self.video_s)
        self._note("video")
        return type("Reader", (), {"frame": np.zeros((720, 960, 3), np.uint8)})()

    def get_current_state(self) -> dict:
        return {"tof": 70 if self.flying else 1, "baro": 0.0}

    def takeoff(self) -> None:
        self._note("takeoff")
        time.sleep(self.climb_s)
        self.flying = True

    def send_rc_control(self, *sticks: int) -> None:
        self._note("rc")

    def land(self) -> None:
        self._note("land")

    def end(self) -> None:
        self._note("end")


def test_fly_counts_the_take_off_delay_from_the_sdk_session_not_from_the_video(monkeypatch):
    """The twin's world (and a real mission) starts at ``command``: a clock started once the video had opened
    took off late by the stream's opening time. After the blocking take-off the clock resumes (no burst of
    the missed periods' ``rc`` commands)."""
    djitellopy = pytest.importorskip("djitellopy")
    from marl_land.tello.fly import fly

    monkeypatch.setattr(djitellopy, "Tello", _ClockTello)
    result = fly("level2_no_avoidance", max_time=3.5)  # its takeoff_delay: 3 s
    log = _ClockTello.last.log
    at = {what: t for t, what in reversed(log)}  # the first time of each call
    assert at["video"] - at["connect"] >= _ClockTello.video_s - 0.05
    assert at["takeoff"] - at["connect"] == pytest.approx(3.0, abs=0.25)
    climbed = at["takeoff"] + _ClockTello.climb_s
    burst = [t for t, what in log if what == "rc" and climbed <= t < climbed + 0.1]
    assert len(burst) <= 15  # about one a control period (48 Hz; 5 in 0.1 s), not the climb's 48 at once
    assert [s for _, s in result["states"]][:2] == ["takeoff", "normal"]


def test_user_errors_are_one_line_and_exit_2(capsys):
    from marl_land.cli import main

    assert main(["tello", "no_such_experiment"]) == 2
    assert main(["tello", "paper", "--realtime-factor", "0"]) == 2
    assert main(["tello", "paper", "--bogus"]) == 2
    assert main(["fly", "level2_paper_rule"]) == 2  # no --tello
    assert main(["fly", "no_such_agent", "--tello"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 5 and all(line.startswith("marl-land: error: ") for line in err)


def test_no_unshare_is_a_one_line_error(monkeypatch, tmp_path, capsys):
    from marl_land.cli import main

    monkeypatch.setenv("PATH", str(tmp_path))  # no unshare (nor anything else) on PATH
    monkeypatch.delenv("MARL_LAND_TELLO_NETNS", raising=False)
    assert main(["tello", "paper"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["marl-land: error: the Tello twin needs util-linux's `unshare` for its network namespace"]


# ------------------------------------------------------------------------------------- the client side
def _client(scenario: str, out: str) -> None:
    import socket
    import threading

    from djitellopy import Tello

    from marl_land.tello.netns import interfaces
    from marl_land.tello.protocol import Command, parse

    Tello.LOGGER.setLevel("WARNING")
    res: dict = {"interfaces": interfaces()}
    t = Tello()
    t.connect()
    res["battery"] = t.get_battery()
    if scenario == "emergency":
        t.takeoff()
        t.emergency()
        time.sleep(2.0)
    elif scenario == "autoland":
        t.takeoff()
        deadline, low_since = time.time() + 40.0, None
        while time.time() < deadline:  # no command: wait until it has been down for a second
            low = t.get_state_field("tof") <= 5
            low_since = (low_since or time.time()) if low else None
            if low_since is not None and time.time() - low_since > 1.0:
                break
            time.sleep(0.1)
        res["height_end"] = t.get_height()
        t.is_flying = False  # it landed by itself
    else:
        t.set_speed(50)
        res["reads"] = {
            "sdk?": t.query_sdk_version(), "speed?": t.query_speed(),
            "wifi?": t.query_wifi_signal_noise_ratio(),
        }  # fmt: skip
        res["bad"] = {c: t.send_command_with_return(c) for c in ("bogus", "forward 10", "cw 400")}
        t.set_speed(100)
        t.streamon()
        reader = t.get_frame_read()
        deadline = time.time() + 10
        while reader.frame.shape != (720, 960, 3) and time.time() < deadline:
            time.sleep(0.05)
        frame = reader.frame
        res["frame_shape"], res["frame_std"] = list(frame.shape), float(frame.std())
        t.takeoff()
        time.sleep(1.0)
        res["height"], res["tof"] = t.get_height(), t.get_state_field("tof")
        t.query_battery()  # its arrival time marks the ground truth of the two reads above
        t.move_forward(50)
        t.rotate_clockwise(90)
        time.sleep(0.3)
        res["yaw_after_cw"] = t.get_yaw()
        start = time.time()
        while time.time() - start < 2.5:
            t.send_rc_control(0, 50, 0, 0)
            if time.time() - start > 2.0 and "vgx" not in res:
                res["vgx"] = t.get_speed_x()
            time.sleep(0.05)
        t.send_rc_control(0, 0, 0, 0)
        time.sleep(1.0)
        # Fuzz from a second socket: replies come back to it, not to djitellopy's.
        rng = np.random.default_rng(1234)
        words = [
            "command", "takeoff", "land", "forward", "cw", "go", "curve", "speed", "rc", "flip", "battery?",
            "emergency", "stop", "up", "wifi", "x" * 200, "", "-", "1e9", "nan", "inf",
        ]  # fmt: skip
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("", 9001))
        sock.settimeout(0.1)
        replies: list[str] = []

        def collect() -> None:
            # Until 1.5 s of the client's clock (the twin's, with --clock sim) without a reply.
            last = time.time()
            while time.time() - last < 1.5:
                try:
                    replies.append(sock.recv(2048).decode("ascii", "replace"))
                except TimeoutError:
                    continue
                last = time.time()

        reader_thread = threading.Thread(target=collect)
        reader_thread.start()
        sent = expected = 0
        while sent < FUZZ_DATAGRAMS:
            kind = rng.integers(3)
            if kind == 0:
                data = rng.bytes(int(rng.integers(0, 300)))
            elif kind == 1:
                n = int(rng.integers(1, 8))
                data = " ".join(str(rng.choice(words)) for _ in range(n)).encode()
            else:
                name = str(rng.choice(words[:16]))
                args = [
                    str(rng.choice([rng.integers(-(10**6), 10**6), rng.normal() * 1e3])) for _ in range(4)
                ]
                data = " ".join([name, *args[: int(rng.integers(0, 5))]]).encode()
            parsed = parse(data)
            if isinstance(parsed, Command):
                continue  # a valid command is not bad input (and could land or stop the drone)
            expected += isinstance(parsed, str)
            sock.sendto(data, ("192.168.10.1", 8889))
            sent += 1
            if sent % 20 == 0:
                time.sleep(0.01)
        reader_thread.join()
        res["fuzz"] = {
            "sent": sent, "expected_replies": expected, "replies": len(replies),
            "non_error_replies": [r for r in replies if not r.startswith("error")][:5],
        }  # fmt: skip
        res["after_fuzz"] = {"command": t.send_control_command("command")}
        res["height_after_fuzz"] = t.get_height()
        t.land()
    t.end()
    Path(out).write_text(json.dumps(res))


if __name__ == "__main__" and len(sys.argv) == 4 and sys.argv[1] == "client":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    _client(sys.argv[2], sys.argv[3])
