"""The twin's simulated clock as a client sees it: it follows the world, never runs back, outlives the
twin."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from marl_land.tello import clock as clk


@pytest.fixture
def shared():
    c = clk.SharedClock(rate=1.0, max_extrapolation_s=0.02)
    yield c
    c.close()


def test_wall_time_until_the_session_then_the_worlds(shared: clk.SharedClock) -> None:
    client = clk.ClientClock(shared.path)
    before = time.time()
    assert abs(client.time() - before) < 0.5  # no session yet: the wall clock
    shared.start_session(0.0)
    start = shared.publish(0.0)
    shared.publish(100.0)  # the world ran 100 s ahead of the wall (a fast twin)
    assert client.time() == pytest.approx(start + 100.0, abs=0.05)
    # The world stops (a starved twin): the client's clock runs at most one period past the last update.
    time.sleep(0.1)
    assert client.time() == pytest.approx(start + 100.0 + 0.02, abs=1e-6)


def test_never_backwards_and_sleep_waits_for_the_world(shared: clk.SharedClock) -> None:
    client = clk.ClientClock(shared.path)
    shared.start_session(0.0)
    start = shared.publish(0.0)
    shared.publish(10.0)
    high = client.time()
    shared.publish(9.0)  # an earlier value (not the twin's way, but a reader must not care)
    assert client.time() >= high
    shared.publish(10.0)
    woke: list[float] = []

    def sleeper() -> None:
        client.sleep(1.0)
        woke.append(time.monotonic())

    import threading

    thread = threading.Thread(target=sleeper)
    t0 = time.monotonic()
    thread.start()
    time.sleep(0.3)
    assert not woke  # the world has not moved: a client second has not passed
    for k in range(1, 60):
        shared.publish(10.0 + k * 0.02)  # the world runs on: 1 s in 50 updates
        time.sleep(0.002)
    thread.join(timeout=5.0)
    assert woke and woke[0] - t0 >= 0.3
    assert client.time() >= start + 11.0 - 1e-6


def test_after_the_twin_ends_the_wall_clock_goes_on(shared: clk.SharedClock) -> None:
    client = clk.ClientClock(shared.path)
    shared.start_session(0.0)
    shared.publish(500.0)
    t = client.time()
    shared.close()
    client.sleep(0.05)  # returns: nothing left to wait for
    assert client.time() >= t + 0.05


def test_a_python_client_follows_the_clock_through_its_environment(shared: clk.SharedClock) -> None:
    shared.start_session(0.0)
    ahead = shared.publish(1000.0) - time.time()  # the world is 1000 s ahead of the wall
    code = "import time; a = time.time(); time.sleep(0.5); print(a, time.time(), time.perf_counter())"
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        env=clk.client_env(shared.path),
        stdout=subprocess.PIPE,
        text=True,
    )
    # The client sleeps half a second of the world's time: it wakes once the world has moved on.
    for k in range(1, 400):
        shared.publish(1000.0 + 0.02 * k)
        time.sleep(0.005)
        if proc.poll() is not None:
            break
    out, _ = proc.communicate(timeout=10)
    a, b, perf = (float(x) for x in out.split())
    assert a - time.time() == pytest.approx(ahead, abs=5.0)
    assert b - a >= 0.5 and perf == pytest.approx(b, abs=0.1)
