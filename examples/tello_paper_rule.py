"""The paper's Level II rule, written as a Tello user writes it: djitellopy + marl_land's perception.

Run it against the twin (the Tello at 192.168.10.1 is the simulated Level II of ``experiments/paper.yaml``)::

    marl-land tello paper -- python examples/tello_paper_rule.py

or, unchanged, on a real Tello in the paper's lab (its Wi-Fi joined; tags 0-5 on the board, the zone where
``worlds/paper_lab.yaml`` puts it). The rule (Sections II-C and III of the paper):

1. take off after ``TAKEOFF_DELAY`` s, then fly towards the landing zone (P control on the PnP position from
   tags 0-5, saturated at ``CRUISE_SPEED``), one velocity command held ``COMMAND_HOLD`` s (the paper's 1 s);
2. on the first YOLOv4-tiny detection of Level I (NMS 0.5 / 0.4): hover (State 1, ``rc 0 0 0 0``), sample
   the best box's centre every ``SAMPLE_PERIOD`` s; when it has moved by more than ``SIGMA`` px since the
   sample ``DT`` s before, Level I has landed (samples only ``DT`` apart can split the touch-down's jump
   into two steps under ``SIGMA``: ``sample_period`` in ``experiments/paper.yaml``);
3. fly to the zone (State 2) and ``land()`` there.

Frames come from ``get_frame_read()`` (960x720) and are resized to 480x360, the size the shipped
calibration (``agents/calibration/paper_lab_level_2.yaml``) was made at; ``SIGMA`` is the paper's 150 px
at 720p, hence 75 px here. Prints each state with its time; exits 0 once landed.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque

import cv2
import numpy as np
from djitellopy import Tello

from marl_land.assets import data_dir
from marl_land.config import load_world
from marl_land.detection.detector import Detector
from marl_land.geometry import camera_mount, tag_map
from marl_land.perception.apriltag import TagDetector
from marl_land.perception.calibration import Calibration
from marl_land.perception.pnp import Localizer

TAKEOFF_DELAY = 8.5  # s on the ground (experiments/paper.yaml: Level I is then over its pad)
CRUISE_SPEED = 0.3  # m/s
CRUISE_GAIN = 0.5  # 1/s: velocity per metre to the zone
COMMAND_HOLD = 1.0  # s each velocity command is held (the paper's latency compensation)
ARRIVE = 0.08  # m from the zone centre: land
DT = 1.5  # s: f(t) = |c(t) - c(t - DT)|
SAMPLE_PERIOD = 0.5  # s between box-centre samples (DT is three of them)
SIGMA = 150.0 * 360 / 720  # px: the paper's 150 px at 720p, at the 360 px frames used here
SIZE = (480, 360)
MAX_TIME = 120.0  # s: give up, land and exit 1


def main() -> int:
    world = load_world("paper_lab")
    me = world.drones["level_2"]
    zone = np.asarray(me.site.position[:2])
    cal = Calibration.from_yaml(data_dir("agents") / "calibration" / "paper_lab_level_2.yaml")
    localizer = Localizer(
        np.asarray(cal.K), np.asarray(cal.dist), camera_mount(me.camera), tag_map(world, range(6)), min_tags=2
    )
    tags = TagDetector()
    detector = Detector.load()  # the shipped YOLOv4-tiny, with the paper's NMS (0.5 / 0.4)

    tello = Tello()
    tello.connect()
    t0 = time.time()  # the mission clock starts with the SDK session (the twin's world does too) ...
    tello.streamon()
    reader = tello.get_frame_read()  # ... and runs while PyAV opens the stream (about 2 s)
    state, position, yaw = "takeoff", None, None
    lag = round(DT / SAMPLE_PERIOD)
    samples: deque[tuple[float, float] | None] = deque(maxlen=lag)  # the last DT of samples, oldest first
    next_sample, next_command = 0.0, 0.0

    def say(new: str) -> None:
        nonlocal state
        state = new
        print(f"{time.time() - t0:7.2f} s  {state}", flush=True)

    say("takeoff")
    time.sleep(max(0.0, TAKEOFF_DELAY - (time.time() - t0)))
    tello.takeoff()
    say("normal")
    last = None
    try:
        while True:
            frame = reader.frame
            if frame is last or frame.shape[:2] != (720, 960):
                time.sleep(0.005)
                continue
            last = frame
            image = cv2.resize(frame, SIZE, interpolation=cv2.INTER_AREA)
            now = time.time() - t0
            if now > MAX_TIME:
                say("timeout")
                tello.land()
                return 1
            fix = localizer.locate(tags.detect(image))
            if fix.ok:
                position, yaw = np.asarray(fix.position), fix.yaw
            # The detector runs in normal flight on every frame, and while waiting only at the samples (the
            # frames in between change nothing; marl_land's PaperLander does the same).
            due = state == "normal" or (state == "waiting" and now >= next_sample)
            boxes = detector(image) if due else []
            if state == "normal" and boxes:
                tello.send_rc_control(0, 0, 0, 0)
                say("waiting")
                samples.append(tuple(boxes[0][0][:2]))
                next_sample = now + SAMPLE_PERIOD
            elif state == "waiting":
                if now >= next_command:  # 0 cm/s on every stick, repeated: the Tello lands after 15 s silent
                    tello.send_rc_control(0, 0, 0, 0)
                    next_command = now + COMMAND_HOLD
                if now >= next_sample:
                    centre = tuple(boxes[0][0][:2]) if boxes else None
                    before = samples[0] if len(samples) == lag else None  # the sample DT ago
                    if centre is not None and before is not None and math.dist(centre, before) > SIGMA:
                        say("moving")
                        next_command = now
                    samples.append(centre)
                    next_sample = now + SAMPLE_PERIOD
            elif state in ("normal", "moving") and position is not None and now >= next_command:
                error = zone - position[:2]
                if np.hypot(*error) < ARRIVE:
                    say("landing")
                    tello.land()
                    say("landed")
                    return 0
                v = CRUISE_GAIN * error
                v *= min(1.0, CRUISE_SPEED / max(float(np.hypot(*v)), 1e-9))
                c, s = math.cos(yaw), math.sin(yaw)
                forward, left = c * v[0] + s * v[1], -s * v[0] + c * v[1]
                tello.send_rc_control(round(-100 * left), round(100 * forward), 0, 0)
                next_command = now + COMMAND_HOLD
    finally:
        tello.end()


if __name__ == "__main__":
    sys.exit(main())
