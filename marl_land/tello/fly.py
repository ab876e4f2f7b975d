"""``marl-land fly AGENT_FILE --tello [HOST]``: a marl_land Level II policy flies a Tello through djitellopy.

The same policy code as in the PettingZoo environment: its observation is built from what a Tello gives
(the video frames of ``get_frame_read()`` and the state stream), its action goes out as ``rc``:

=================  ===========================================================================
observation key    from the Tello
=================  ===========================================================================
``"image"``        the latest decoded 960x720 frame, resized to the camera's render size of the
                   world file (the size the agent's calibration and thresholds are scaled to);
                   black until the stream's first frame
``"image_stamp"``  time the frame was first seen, s on the loop's clock (since the SDK session,
                   less the blocking ``takeoff()``)
``"imu"``          body velocity from ``vgx, vgy, vgz`` (dm/s; heading frame x forward, y right,
                   z down -> FLU, m/s), roll and pitch from the state (deg -> rad, ENU/FLU signs),
                   yaw = the world file's start heading minus the Tello's yaw (clockwise from
                   power-on), body rates by differencing the attitude
``"height"``       ``tof`` (cm -> m)
``"baro"``         ``baro`` (m), less its first reading (the altitude above the take-off point)
=================  ===========================================================================

The action ``[lr, fb, ud, yaw]`` in [-1, 1] is sent as ``rc`` (x 100). Two manoeuvres are the Tello's
own, as on the real drone: the first climb command (``ud`` > 0.2 while on the ground) calls ``takeoff()``,
and a descent below :data:`LAND_BELOW` m calls ``land()``. The loop runs at the world's control rate
(48 Hz), paced to wall time, as the policy's timers count control periods.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

LAND_BELOW = 0.2
"""Height (ToF, m) under which a descending policy's command becomes the Tello's ``land``."""
TAKEOFF_STICK = 0.2
"""``ud`` above which a policy on the ground asks for a take-off (the simulator's threshold)."""


def observation(
    state: dict[str, Any], frame: np.ndarray, stamp: float, size: tuple[int, int], start_yaw: float,
    rates: np.ndarray, baro_zero: float = 0.0,
) -> dict[str, np.ndarray]:  # fmt: skip
    """A policy's observation from a Tello state dict and frame (see the module table).

    Args:
        state: djitellopy's ``get_current_state()``.
        frame: HxWx3 uint8 RGB, as ``get_frame_read().frame``.
        stamp: the frame's arrival time, s.
        size: the render size ``(width, height)`` the policy expects, pixels.
        start_yaw: the drone's heading at power-on, rad (world ENU).
        rates: body rates, rad/s (FLU).
        baro_zero: the ``baro`` reading at the take-off point, m.
    """
    import cv2

    image = (
        frame if frame.shape[1::-1] == tuple(size) else cv2.resize(frame, size, interpolation=cv2.INTER_AREA)
    )
    roll = math.radians(float(state.get("roll", 0)))
    pitch = -math.radians(float(state.get("pitch", 0)))
    yaw = start_yaw - math.radians(float(state.get("yaw", 0)))
    v = (
        float(state.get("vgx", 0)) / 10.0,
        -float(state.get("vgy", 0)) / 10.0,
        -float(state.get("vgz", 0)) / 10.0,
    )
    return {
        "image": np.ascontiguousarray(image),
        "image_stamp": np.array([stamp], np.float32),
        "imu": np.array([*v, roll, pitch, yaw, *rates], np.float32),
        "height": np.array([float(state.get("tof", 0)) / 100.0], np.float32),
        "baro": np.array([float(state.get("baro", 0.0)) - baro_zero], np.float32),
    }


def _open_video(tello: Any, out: list[Any]) -> None:
    """Append ``tello.get_frame_read()`` to ``out`` (or the exception it raised): run in a thread."""
    try:
        out.append(tello.get_frame_read())
    except Exception as e:  # noqa: BLE001 -- handed to the flight loop, which raises it
        out.append(e)


def fly(
    agent_file: str | Path,
    host: str = "192.168.10.1",
    world: str = "paper_lab",
    drone: str | None = None,
    max_time: float = 180.0,
    experiment: str | None = None,
) -> dict[str, Any]:
    """Fly ``agent_file``'s policy on the Tello at ``host``; returns ``{"states": [(t, state)], ...}``.

    With ``experiment``, the world and the agent's parameters are that experiment's (its ``params:``
    overrides applied, as ``marl-land run`` flies it); ``world`` is then ignored.

    Raises:
        ValueError: a bad agent file, world or experiment (one line).
    """
    from djitellopy import Tello

    from marl_land.config import load_agent, load_world
    from marl_land.policies.registry import build_policy

    agent = load_agent(agent_file)
    drone = drone or agent.role
    if experiment is not None:
        from marl_land.config import load_experiment
        from marl_land.runner.experiment import resolve

        resolved = resolve(*load_experiment(experiment))
        spec = resolved.world
        if drone not in spec.drones:
            raise ValueError(f"experiment {experiment}: no drone {drone!r} in world {spec.name}")
        prefix = f"{drone}."
        overrides = {k[len(prefix) :]: v for k, v in resolved.spec.params.items() if k.startswith(prefix)}
        agent = agent.model_copy(update={"params": {**agent.params, **overrides}})
    else:
        spec = load_world(world)
    control_dt = 1.0 / spec.physics.control_hz
    policy = build_policy(agent, spec, control_dt, drone)
    policy.reset(0)
    size = spec.drones[drone].camera.render_resolution or spec.drones[drone].camera.resolution
    start_yaw = spec.drones[drone].start.yaw
    Tello.LOGGER.setLevel("WARNING")
    tello = Tello(host)
    tello.connect()
    # The mission clock starts with the SDK session (the twin's world starts there too), not when the video
    # arrives: djitellopy's get_frame_read() blocks while PyAV probes the stream (about 2 s here), and a
    # policy clock started after it took off 2 s late in the scenario's time -- in the paper flight, after
    # Level I had landed. The stream opens in a thread; until its first frame the policy sees a black image.
    t0 = time.perf_counter()
    tello.streamon()
    readers: list[Any] = []  # the frame reader once open (or the exception that opening it raised)
    threading.Thread(target=_open_video, args=(tello, readers), daemon=True).start()
    no_video = np.zeros((size[1], size[0], 3), np.uint8)  # at the render size: observation() needs no resize
    states: list[tuple[float, str]] = []
    flying, landed = False, False
    last_frame, stamp = None, 0.0
    last_att = None
    rates = np.zeros(3)
    baro_zero = float(tello.get_current_state().get("baro", 0.0))
    tick = 0
    try:
        while not landed and tick * control_dt < max_time:
            now = time.perf_counter() - t0
            if readers and isinstance(readers[0], Exception):
                raise readers[0]
            frame = readers[0].frame if readers else no_video
            if frame is not last_frame:
                last_frame, stamp = frame, now
            state = tello.get_current_state()
            att = np.radians([state.get("roll", 0), -state.get("pitch", 0), -state.get("yaw", 0)])
            if last_att is not None:
                d = (att - last_att + math.pi) % (2 * math.pi) - math.pi
                rates = d / control_dt
            last_att = att
            obs = observation(state, frame, stamp, size, start_yaw, rates, baro_zero)
            action = policy.act(obs)
            name = str(policy.debug.get("state", "n/a"))
            if not states or states[-1][1] != name:
                states.append((round(now, 2), name))
                print(f"{now:7.2f} s  {name}", flush=True)
            if not flying:
                if action[2] > TAKEOFF_STICK and name != "landed":
                    began = time.perf_counter()
                    tello.takeoff()  # blocks until the firmware's climb is done (a few seconds)
                    flying = True
                    # The policy did not run meanwhile: its clock resumes where it stopped, instead of
                    # catching up by sending a second of control periods' rc commands at once.
                    t0 += time.perf_counter() - began
            elif action[2] < 0 and float(obs["height"][0]) < LAND_BELOW:
                tello.land()
                flying, landed = False, True
                states.append((round(time.perf_counter() - t0, 2), "landed"))
                print(f"{states[-1][0]:7.2f} s  landed (Tello land)", flush=True)
            else:
                tello.send_rc_control(*(int(round(float(a) * 100)) for a in action))
            tick += 1
            ahead = t0 + tick * control_dt - time.perf_counter()
            if ahead > 0:
                time.sleep(ahead)
            elif ahead < -1.0:  # far behind (a slow machine): skip the missed periods' wall time
                t0 -= ahead + 1.0
    finally:
        if flying:
            tello.land()
        tello.end()
    return {"states": states, "landed": landed, "ticks": tick}
