"""Figures of the Tello twin: real-time factor over a minute of flight, state rate and video frame rate at
the client, and the latency from a rendered frame to the same frame decoded at the client.

``python benchmarks/tello.py [--seconds 60] [--experiment paper] [--json]`` runs ``marl-land tello`` with
this file as its client (``python benchmarks/tello.py client OUT.json SECONDS``). The client speaks the SDK on
raw sockets (as djitellopy does, without its 0.1 s pause between commands) so that it can count every state
datagram and decode the video itself from the first datagram on (PyAV's H.264 parser and decoder: what
``get_frame_read()`` runs): decoded frame k is the twin's sent frame k (the veth pair loses nothing; the
script checks the counts). Its flight: take off, then ``rc`` sticks at 20 Hz flying a slow circle for
SECONDS, then land.

Figures (wall-clock times from ``time.time()``, one clock for both namespaces):

* ``realtime_factor``: simulated time / wall time between the take-off command and the last ``rc``
  (``tello/commands.jsonl``);
* ``state_hz``: state datagrams the client received per second over the flight;
* ``video_fps_client``: frames decoded per second at the client over the flight;
* ``latency_ms``: decoded at the client minus delivered by the camera sensor at the twin (the paper
  experiment adds no image latency on purpose), median and 95th percentile.
"""

from __future__ import annotations

import argparse
import json
import math
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
TWIN = ("192.168.10.1", 8889)


def _client(out: str, seconds: float) -> None:
    import av

    cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cmd.bind(("", 8889))
    cmd.settimeout(30.0)
    state = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    state.bind(("", 8890))
    state.settimeout(0.5)
    video = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    video.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    video.bind(("", 11111))
    video.settimeout(0.5)
    stop = threading.Event()
    state_times: list[float] = []
    frame_times: list[float] = []

    def states() -> None:
        while not stop.is_set():
            try:
                state.recv(2048)
            except TimeoutError:
                continue
            state_times.append(time.time())

    def frames() -> None:
        dec = av.CodecContext.create("h264", "r")
        while not stop.is_set():
            try:
                data = video.recv(2048)
            except TimeoutError:
                continue
            for packet in dec.parse(data):
                for _ in dec.decode(packet):
                    frame_times.append(time.time())

    def send(text: str) -> str:
        cmd.sendto(text.encode(), TWIN)
        return cmd.recv(1024).decode()

    threads = [threading.Thread(target=states), threading.Thread(target=frames)]
    for t in threads:
        t.start()
    assert send("command") == "ok"
    assert send("streamon") == "ok"
    assert send("takeoff") == "ok"
    t_start = time.time()
    while (now := time.time()) - t_start < seconds:
        phase = 2 * math.pi * (now - t_start) / 20.0
        lr, fb = round(30 * math.cos(phase)), round(30 * math.sin(phase))
        cmd.sendto(f"rc {lr} {fb} 0 0".encode(), TWIN)
        time.sleep(0.05)
    cmd.sendto(b"rc 0 0 0 0", TWIN)
    t_end = time.time()
    assert send("land") == "ok"
    stop.set()
    for t in threads:
        t.join()
    Path(out).write_text(
        json.dumps(
            {"t_start": t_start, "t_end": t_end, "state_times": state_times, "frame_times": frame_times}
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="flight time with rc sticks, wall s")
    parser.add_argument("--experiment", default="paper")
    parser.add_argument("--realtime-factor", type=float, default=1.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out, run_dir = Path(tmp) / "client.json", Path(tmp) / "run"
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "marl_land.cli",
                "tello",
                args.experiment,
                "--no-video",
                "--out",
                str(run_dir),
                "--realtime-factor",
                str(args.realtime_factor),
                "--",
                sys.executable,
                __file__,
                "client",
                str(out),
                str(args.seconds),
            ],  # fmt: skip
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            sys.exit(proc.stderr[-3000:])
        client = json.loads(out.read_text())
        rows = [json.loads(line) for line in (run_dir / "tello" / "commands.jsonl").read_text().splitlines()]
        video = np.loadtxt(run_dir / "tello" / "video.csv", delimiter=",", skiprows=1, ndmin=2)
    takeoff = next(r for r in rows if r.get("command") == "takeoff")
    last_rc = [r for r in rows if str(r.get("command", "")).startswith("rc ")][-1]
    rtf = (last_rc["time"] - takeoff["time"]) / (last_rc["wall"] - takeoff["wall"])
    t0, t1 = client["t_start"], client["t_end"]
    states = np.asarray(client["state_times"])
    decoded = np.asarray(client["frame_times"])
    n = min(len(decoded), len(video))
    latency = (decoded[:n] - video[:n, 2]) * 1000.0
    in_flight = (decoded >= t0) & (decoded <= t1)
    result = {
        "experiment": args.experiment,
        "flight_wall_s": round(t1 - t0, 2),
        "realtime_factor": round(rtf, 4),
        "state_hz": round(float(((states >= t0) & (states <= t1)).sum() / (t1 - t0)), 2),
        "video_fps_client": round(float(in_flight.sum() / (t1 - t0)), 2),
        "frames_sent": len(video),
        "frames_decoded": len(decoded),
        "latency_ms_median": round(float(np.median(latency)), 1),
        "latency_ms_p95": round(float(np.percentile(latency, 95)), 1),
        "latency_ms_max": round(float(latency.max()), 1),
    }
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:20s} {value}")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "client":
        _client(sys.argv[2], float(sys.argv[3]))
    else:
        main()
