"""The gl renderer against PyBullet's TinyRenderer: shading, geometry, masks, depth, scene sync, choice.

Exactness of tag corners against ``K [R | t]`` for every renderer is in tests/sim/test_camera.py; here the
paper lab's own cameras are checked to the issue's 0.5 px, and gl against tiny.
"""

from __future__ import annotations

import math
import os
import warnings

import cv2
import numpy as np
import pybullet as p
import pytest
from pupil_apriltags import Detector

from marl_land.sim import gl as gl_mod
from marl_land.sim import renderer as rend_mod
from marl_land.sim import tags
from marl_land.sim.camera import Camera, Intrinsics, Lighting, look_at, project_points
from marl_land.sim.world import World

ok, why = gl_mod.gl_available()
needs_gl = pytest.mark.skipif(not ok, reason=f"no OpenGL context: {why}")


@pytest.fixture()
def client():
    c = p.connect(p.DIRECT)
    yield c
    p.disconnect(physicsClientId=c)
    rend_mod.forget_client(c)


def _box(c: int, half, rgba, pos=(0, 0, 0), orn=(0, 0, 0, 1)) -> int:
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=list(half), rgbaColor=list(rgba), physicsClientId=c)
    return p.createMultiBody(0, -1, vis, list(pos), list(orn), physicsClientId=c)


def world_with(renderer: str, monkeypatch) -> World:
    monkeypatch.setenv("MARL_LAND_RENDERER", renderer)
    return World("paper_lab")


# ------------------------------------------------------------------------------------------ shading
@needs_gl
def test_shading_equals_tinyrenderer_for_random_lights_and_orientations(client: int) -> None:
    """TinyRenderer's integer shading, reproduced: ambient, diffuse, its world-z specular, light colour."""
    body = _box(client, (1, 1, 0.01), (0.8, 0.5, 0.3, 1))
    intr = Intrinsics.from_fov(32, 32, 30)
    tiny = Camera(client, intr, np.eye(4), renderer="tiny")
    gl = Camera(client, intr, np.eye(4), renderer="gl")
    rng = np.random.default_rng(0)
    worst = 0
    for _ in range(40):
        light = Lighting(
            direction=tuple(rng.normal(size=3)),
            color=tuple(rng.uniform(0.5, 1.0, 3)),
            ambient=rng.uniform(0.3, 0.7),
            diffuse=rng.uniform(0.2, 0.6),
            specular=rng.uniform(0.0, 0.3),
        )
        q = p.getQuaternionFromEuler([rng.uniform(0, math.pi), 0.0, rng.uniform(-3, 3)])
        p.resetBasePositionAndOrientation(body, [0, 0, 0], q, physicsClientId=client)
        n = np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)[:, 2]
        T = look_at(3 * n, (0, 0, 0), up=(0, 0, 1) if abs(n[2]) < 0.9 else (0, 1, 0))
        a = tiny.render(T, light)[16, 16].astype(int)
        b = gl.render(T, light)[16, 16].astype(int)
        worst = max(worst, int(np.abs(a - b).max()))
    assert worst <= 1


@needs_gl
def test_background_is_white_and_zero_alpha_shapes_are_not_drawn(client: int) -> None:
    _box(client, (0.5, 0.5, 0.5), (1, 0, 0, 0))  # invisible (TinyRenderer discards alpha 0)
    image, mask = Camera(client, Intrinsics.from_fov(16, 16, 60), np.eye(4), renderer="gl").render_with_mask(
        look_at((3, 0, 0), (0, 0, 0))
    )
    assert (image == 255).all() and (mask == -1).all()


# --------------------------------------------------------------------------------- the paper lab
def _lab_views(world: World) -> None:
    """Level I over its pad at 1.2 m, Level II 1 m up at its start: both see tags."""
    c, pad = world.client, world.spec.site("level_1").position
    l1, l2 = world.drones["level_1"], world.drones["level_2"]
    q1 = p.getQuaternionFromEuler([0.02, 0.03, 0.4])
    p.resetBasePositionAndOrientation(l1.body_id, (pad[0] + 0.05, pad[1] - 0.08, 1.2), q1, physicsClientId=c)
    pos, orn = p.getBasePositionAndOrientation(l2.body_id, physicsClientId=c)
    p.resetBasePositionAndOrientation(l2.body_id, (pos[0], pos[1], 1.0), orn, physicsClientId=c)
    l1.read_state()
    l2.read_state()


def _tag_truth(world: World) -> dict[int, np.ndarray]:
    spec = world.spec
    truth = {
        t.id: tags.tag_corners_world(t.size, t.position, p.getQuaternionFromEuler(t.rpy)) for t in spec.tags
    }
    pad = spec.site("level_1")
    centre = (pad.position[0], pad.position[1], pad.position[2] + pad.thickness + 5e-4)
    truth[pad.tag_id] = tags.tag_corners_world(
        pad.tag_size, centre, p.getQuaternionFromEuler([0, 0, pad.yaw])
    )
    return truth


def _detected(world: World, name: str) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    cam = world.cameras[name]
    T = world.T_world_body(name)
    image = cam.render(T, world.lighting)
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    found = {
        d.tag_id: tags.apriltag_to_opencv_pixels(d.corners)
        for d in Detector(families="tag36h11", quad_decimate=1.0).detect(gray)
    }
    truth = _tag_truth(world)
    K, Twc = cam.render_intrinsics.K, cam.T_world_camera(T)
    return found, {k: project_points(K, Twc, truth[k]) for k in found}


@pytest.fixture(scope="module")
def lab_corners():
    """Detected and projected tag corners in both cameras, rendered by tiny and by gl."""
    if not ok:
        pytest.skip(f"no OpenGL context: {why}")
    out = {}
    mp = pytest.MonkeyPatch()
    try:
        for renderer in ("tiny", "gl"):
            with world_with(renderer, mp) as world:
                assert world.renderer == renderer
                _lab_views(world)
                for name in ("level_1", "level_2"):
                    out[renderer, name] = _detected(world, name)
    finally:
        mp.undo()
    return out


@pytest.mark.parametrize("name", ["level_1", "level_2"])
def test_gl_tag_corners_within_half_a_pixel_of_the_projection(lab_corners, name: str) -> None:
    found, projected = lab_corners["gl", name]
    assert len(found) >= (1 if name == "level_1" else 4)
    worst = max(float(np.abs(found[k] - projected[k]).max()) for k in found)
    assert worst < 0.5


@pytest.mark.parametrize("name", ["level_1", "level_2"])
def test_gl_and_tiny_corners_within_half_a_pixel_of_each_other(lab_corners, name: str) -> None:
    gl_found, _ = lab_corners["gl", name]
    tiny_found, _ = lab_corners["tiny", name]
    common = set(gl_found) & set(tiny_found)
    assert common == set(tiny_found)  # gl finds every tag TinyRenderer's image shows
    assert max(float(np.abs(gl_found[k] - tiny_found[k]).max()) for k in common) < 0.5


@needs_gl
def test_gl_images_and_masks_match_tinyrenderer_in_the_lab(monkeypatch) -> None:
    """Same views, both renderers: images differ only where textures are minified (gl filters,
    TinyRenderer takes the nearest texel) and a little on the zone disc (its caps are fanned differently
    from bullet3's hull); the masks agree to a few edge pixels."""
    frames = {}
    for renderer in ("tiny", "gl"):
        with world_with(renderer, monkeypatch) as world:
            _lab_views(world)
            for name in ("level_1", "level_2"):
                frames[renderer, name] = world.cameras[name].render_with_mask(
                    world.T_world_body(name), world.lighting
                )
    for name in ("level_1", "level_2"):
        (a, ma), (b, mb) = frames["tiny", name], frames["gl", name]
        diff = np.abs(a.astype(int) - b.astype(int))
        assert diff.mean() < 3.0  # measured: 1.5 (level_1) and 1.0 (level_2)
        assert (ma != mb).mean() < 1e-3
        assert set(np.unique(ma)) == set(np.unique(mb))
        # Untextured, flat surfaces (floor, board, pad, drones) shade identically away from edges.
        interior = cv2.erode(((ma == mb) & (ma >= 0) & (ma <= 1)).astype(np.uint8), np.ones((3, 3)))
        pix = diff[interior.astype(bool)] if diff.ndim == 2 else diff[interior.astype(bool)].max(axis=-1)
        assert pix.size > 1000 and np.percentile(pix, 99) == 0


@needs_gl
def test_cameras_of_different_sizes_interleaved_render_as_alone(monkeypatch) -> None:
    """Two cameras of different sizes share the context and are drawn in turns, as in the env: each frame
    is the one the camera draws alone (a viewport left from the other camera would scale the image)."""
    with world_with("gl", monkeypatch) as world:
        _lab_views(world)
        alone = {name: world.render_camera(name) for name in ("level_1", "level_2")}
        for _ in range(2):
            for name in ("level_2", "level_1", "level_1", "level_2"):
                np.testing.assert_array_equal(world.render_camera(name), alone[name])
        overview = world.render_overview(200, 150)
        np.testing.assert_array_equal(world.render_camera("level_1"), alone["level_1"])
        assert overview.shape == (150, 200, 3)


@needs_gl
def test_level1_true_box_is_the_same_from_both_renderers(monkeypatch) -> None:
    from marl_land.envs.sensors import mask_box

    boxes = {}
    for renderer in ("tiny", "gl"):
        with world_with(renderer, monkeypatch) as world:
            c = world.client
            l1 = world.drones["level_1"]
            p.resetBasePositionAndOrientation(l1.body_id, (0.0, 3.1, 0.8), (0, 0, 0, 1), physicsClientId=c)
            l1.read_state()
            _, mask = world.cameras["level_2"].render_with_mask(world.T_world_body("level_2"), world.lighting)
            boxes[renderer] = mask_box(mask, l1.body_id)
    assert boxes["tiny"] is not None
    np.testing.assert_allclose(boxes["gl"], boxes["tiny"], atol=1.0)


# ------------------------------------------------------------------------------------------- depth
@needs_gl
@pytest.mark.parametrize("renderer", ["tiny", "gl"])
def test_depth_is_the_distance_along_the_optical_axis(client: int, renderer: str) -> None:
    _box(client, (5, 5, 0.01), (0.5, 0.5, 0.5, 1), pos=(0, 0, -0.01))  # top face at z = 0
    cam = Camera(client, Intrinsics.from_fov(64, 48, 60), np.eye(4), renderer=renderer, near=0.05, far=50)
    frame = cam.render_frame(look_at((0.2, -0.1, 2.5), (0.2, -0.1, 0.0), up=(0, 1, 0)), depth=True)
    assert frame.depth is not None and frame.depth.shape == (48, 64) and frame.depth.dtype == np.float32
    np.testing.assert_allclose(frame.depth, 2.5, rtol=2e-3)


@needs_gl
def test_depth_is_inf_where_nothing_is_seen(client: int) -> None:
    cam = Camera(client, Intrinsics.from_fov(16, 16, 60), np.eye(4), renderer="gl")
    frame = cam.render_frame(look_at((0, 0, 1), (0, 0, 2), up=(0, 1, 0)), depth=True)
    assert np.isinf(frame.depth).all() and frame.mask is None


@needs_gl
def test_tags_one_mm_proud_survive_at_distance(client: int) -> None:
    """24-bit depth: a tag 1 mm in front of its board stays in front at 6 m with near = 0.05 m (PyBullet's
    EGL plugin on llvmpipe has 16 bits and loses it)."""
    q = p.getQuaternionFromEuler([math.pi / 2, 0, 0])
    _box(client, (0.85, 0.55, 0.01), (1, 1, 1, 1), pos=(0, 6.011, 1.0), orn=q)
    tags.create_tag_body(client, 3, 0.5, (0, 6.0 - 0.001 + 0.0, 1.0), q)
    cam = Camera(client, Intrinsics.from_fov(480, 360, 82.6), np.eye(4), renderer="gl", near=0.05)
    image = cam.render(look_at((0, 0, 1.0), (0, 6, 1.0)))
    found = Detector(families="tag36h11").detect(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY))
    assert [d.tag_id for d in found] == [3]


# -------------------------------------------------------------------------------------- scene sync
@needs_gl
def test_bodies_added_recoloured_moved_and_removed_after_the_first_frame_appear_as_they_are(
    client: int,
) -> None:
    cam = Camera(client, Intrinsics.from_fov(32, 32, 40), np.eye(4), renderer="gl")
    T = look_at((3, 0, 0), (0, 0, 0))
    assert (cam.render(T) == 255).all()
    body = _box(client, (0.3, 0.3, 0.3), (1, 0, 0, 1))
    image, mask = cam.render_with_mask(T)
    assert image[16, 16, 0] > 100 and image[16, 16, 1] == 0 and mask[16, 16] == body
    p.changeVisualShape(body, -1, rgbaColor=[0, 0, 1, 1], physicsClientId=client)
    image = cam.render(T)
    assert image[16, 16, 2] > 100 and image[16, 16, 0] == 0
    p.resetBasePositionAndOrientation(body, (0, 5, 0), (0, 0, 0, 1), physicsClientId=client)
    assert (cam.render(T) == 255).all()
    p.removeBody(body, physicsClientId=client)
    assert (cam.render_with_mask(T)[1] == -1).all()


@needs_gl
def test_one_context_per_process_across_worlds_and_resets(monkeypatch) -> None:
    ctx = gl_mod.gl_context()
    with world_with("gl", monkeypatch) as a, world_with("gl", monkeypatch) as b:
        assert a.cameras["level_2"].renderer == b.cameras["level_2"].renderer == "gl"
        a.render_camera("level_2")
        b.render_camera("level_1")
    assert gl_mod.gl_context() is ctx


# ---------------------------------------------------------------------------------- choosing one
def test_auto_falls_back_to_tiny_with_one_warning_naming_what_to_install(monkeypatch) -> None:
    monkeypatch.delenv("MARL_LAND_RENDERER", raising=False)
    monkeypatch.setattr(gl_mod, "gl_available", lambda: (False, "no EGL here; apt-get install libegl1"))
    monkeypatch.setattr(rend_mod, "_AUTO_WARNED", set())
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        assert rend_mod.resolve_renderer("auto") == "tiny"
        assert rend_mod.resolve_renderer("auto") == "tiny"
    messages = [str(w.message) for w in record]
    assert len(messages) == 1 and "apt-get install libegl1" in messages[0]
    # Asked for by name where it cannot run: one clear error naming the field, before any frame.
    with pytest.raises(ValueError, match=r"^renderer: gl cannot run here \(no EGL here"):
        rend_mod.resolve_renderer("gl")
    monkeypatch.setenv("MARL_LAND_RENDERER", "gl")
    with pytest.raises(ValueError, match="^MARL_LAND_RENDERER: gl cannot run here"):
        rend_mod.resolve_renderer("auto")


def test_environment_variable_overrides_the_world_file_and_is_checked(monkeypatch) -> None:
    monkeypatch.setenv("MARL_LAND_RENDERER", "tiny")
    assert rend_mod.resolve_renderer("gl") == "tiny"
    monkeypatch.setenv("MARL_LAND_RENDERER", "vulkan")
    with pytest.raises(ValueError, match="MARL_LAND_RENDERER must be one of auto, gl, tiny, egl"):
        rend_mod.resolve_renderer("auto")


def test_world_file_renderer_is_validated() -> None:
    from marl_land.config import load_world

    spec = load_world("paper_lab")
    assert spec.renderer == "auto"
    with pytest.raises(ValueError, match="renderer"):
        type(spec).model_validate({**spec.model_dump(), "renderer": "vulkan"})


def test_gl_unavailable_is_a_clear_error(monkeypatch) -> None:
    monkeypatch.setattr(gl_mod, "_context_or_error", lambda: (None, "disabled by the test"))
    with pytest.raises(gl_mod.GLUnavailable, match="gl renderer is unavailable: disabled by the test"):
        gl_mod.gl_context()


@needs_gl
def test_status_names_the_context() -> None:
    status = rend_mod.renderer_status()
    assert status["gl_available"] is True and status["gl"]["renderer"]
    assert status["auto"] == (os.environ.get("MARL_LAND_RENDERER") or "gl")


@needs_gl
def test_gl_still_draws_after_the_egl_plugin_took_the_current_context(client: int) -> None:
    """PyBullet's EGL plugin makes its own OpenGL context current; gl frames must not go to it."""
    if not rend_mod._egl_probe()[0]:
        pytest.skip("EGL plugin unavailable")
    other = p.connect(p.DIRECT)
    try:
        assert rend_mod.enable_egl(other)
        Camera(other, Intrinsics.from_fov(16, 16, 60), np.eye(4), renderer="egl").render(np.eye(4))
        body = _box(client, (0.3, 0.3, 0.3), (1, 0, 0, 1))
        _, mask = Camera(client, Intrinsics.from_fov(32, 32, 40), np.eye(4), renderer="gl").render_with_mask(
            look_at((3, 0, 0), (0, 0, 0))
        )
        assert mask[16, 16] == body
        assert gl_mod.gl_info()["renderer"]
    finally:
        p.disconnect(physicsClientId=other)
        rend_mod.forget_client(other)


@pytest.mark.parametrize("renderer", ["gl", "tiny", "egl"])
@pytest.mark.slow
def test_no_renderer_offered_gives_a_blank_or_featureless_camera(renderer: str, monkeypatch) -> None:
    """The paper lab flown 40 steps from seed 3 (where PyBullet's EGL plugin, loaded after the scene was
    built, once gave Level II a uniform sky): Level II's camera shows the board's tags, and Level I's,
    over its pad, tag 6, whatever renderer draws them."""
    if renderer == "gl" and not ok:
        pytest.skip(f"no OpenGL context: {why}")
    if renderer == "egl" and not rend_mod._egl_probe()[0]:
        pytest.skip("EGL plugin unavailable")
    from marl_land.envs.landing import LandingEnv
    from marl_land.perception.apriltag import TagDetector

    monkeypatch.setenv("MARL_LAND_RENDERER", renderer)
    env = LandingEnv(world="paper_lab")
    try:
        obs, _ = env.reset(seed=3)
        assert env.sim is not None and env.sim.renderer == renderer
        up = np.array([0.0, 0.0, 0.6, 0.0], np.float32)
        for _ in range(40):
            obs, *_ = env.step({name: up for name in env.agents})
        front = obs["level_2"]["image"]
        assert front.std() > 30 and len(np.unique(front)) > 50
        assert {d.id for d in TagDetector().detect(front)} >= {0, 1, 2, 3, 4, 5}
        sim = env.sim
        l1 = sim.drones["level_1"]
        pad = sim.spec.site("level_1").position
        p.resetBasePositionAndOrientation(
            l1.body_id, (pad[0], pad[1], 1.0), (0, 0, 0, 1), physicsClientId=sim.client
        )
        l1.read_state()
        down = sim.render_camera("level_1")
        assert down.std() > 30 and 6 in {d.id for d in TagDetector().detect(down)}
    finally:
        env.close()


def test_c_stdout_is_sent_to_stderr_within_the_guard() -> None:
    """What the EGL plugin printf()s must not reach standard output (the CLI's --json)."""
    import subprocess
    import sys

    code = (
        "import ctypes, sys\n"
        "from marl_land.sim.renderer import c_stdout_to_stderr\n"
        "libc = ctypes.CDLL(None)\n"
        "with c_stdout_to_stderr():\n"
        "    libc.printf(b'from C\\n')\n"
        "print('from Python')\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert res.stdout == "from Python\n" and "from C" in res.stderr


@needs_gl
def test_a_rotor_disc_is_shaded_as_tinyrenderer_shades_it(client: int) -> None:
    """PyBullet's cylinders carry hull normals (normalize(position)): a thin disc looks lit from the side.
    Flat caps (the first gl version) drew Level I's rotors ~50 grey levels brighter and moved the
    detector's boxes; measured now: 0.7-0.9 grey levels apart on average."""
    vis = p.createVisualShape(
        p.GEOM_CYLINDER, radius=0.09, length=0.004, rgbaColor=[0.7, 0.7, 0.75, 1], physicsClientId=client
    )
    body = p.createMultiBody(0, -1, vis, [0, 0, 0], physicsClientId=client)
    intr = Intrinsics.from_fov(96, 96, 40)
    for eye in [(0.3, -0.3, 0.4), (0.0, 0.0, 0.5), (0.4, 0.1, 0.1)]:
        T = look_at(eye, (0, 0, 0), up=(0, 1, 0) if eye[:2] == (0.0, 0.0) else (0, 0, 1))
        a, ma = Camera(client, intr, np.eye(4), renderer="tiny").render_with_mask(T, Lighting())
        b, mb = Camera(client, intr, np.eye(4), renderer="gl").render_with_mask(T, Lighting())
        disc = (ma == body) & (mb == body)
        assert disc.sum() > 1000
        assert np.abs(a.astype(int) - b.astype(int)).max(axis=-1)[disc].mean() < 2.0


def test_run_with_gl_asked_for_where_it_cannot_run_is_one_error_line(monkeypatch, tmp_path, capsys) -> None:
    from marl_land.cli import main

    monkeypatch.setattr(gl_mod, "gl_available", lambda: (False, "no EGL here"))
    monkeypatch.setenv("MARL_LAND_RENDERER", "gl")
    rc = main(["run", "ci_smoke", "--workers", "1", "--no-video", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert (
        err[-1] == "marl-land: error: MARL_LAND_RENDERER: gl cannot run here (no EGL here); use auto or tiny"
    )
    assert "Traceback" not in "\n".join(err)


# ------------------------------------------------------------------------------------ llvmpipe's threads
def _on_llvmpipe() -> bool:
    return ok and "llvmpipe" in gl_mod.gl_info()["renderer"].lower()


needs_llvmpipe = pytest.mark.skipif(not _on_llvmpipe(), reason="the OpenGL context is not Mesa's llvmpipe")

_RENDER_LOOP = """
import json, os, sys, warnings
import numpy as np
if sys.argv[2] == "no-fix":
    import marl_land.sim.gl as gl
    gl.rasterize_in_calling_thread = lambda: None  # llvmpipe's threads as LP_NUM_THREADS asks
from marl_land.envs.landing import LandingEnv
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    env = LandingEnv(world="paper_lab", render_cameras=True, max_cycles=10**9)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for k in range(int(sys.argv[1])):
        if not env.agents:
            env.reset(seed=k)
        env.step({a: np.array([*rng.uniform(-0.3, 0.3, 2), 0.3, 0.0], np.float32) for a in env.agents})
threads = [open(f"/proc/self/task/{t}/comm").read().strip() for t in os.listdir("/proc/self/task")]
env.close()
print(json.dumps({"threads": threads, "warnings": [str(w.message) for w in caught]}))
"""


@needs_llvmpipe
@pytest.mark.slow
def test_llvmpipe_rasterizes_in_the_drawing_thread_whatever_lp_num_threads_says() -> None:
    """No rasterizer thread, so no fence race (marl_land.sim.gl): the user's LP_NUM_THREADS is replaced."""
    import json
    import subprocess
    import sys

    env = {**os.environ, "LP_NUM_THREADS": "2"}
    cmd = [sys.executable, "-c", _RENDER_LOOP, "20", "fix"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not [t for t in out["threads"] if t.startswith("llvmpipe-")], out["threads"]
    assert [w for w in out["warnings"] if w.startswith("LP_NUM_THREADS=2 replaced by 0")]


@needs_llvmpipe
@pytest.mark.slow
def test_no_fence_is_freed_while_a_rasterizer_thread_still_writes_to_it(tmp_path) -> None:
    """The race harness (marl_land/bench/native/llvmpipe_race.c): each llvmpipe rasterizer thread pauses
    before it releases a mutex, and a block freed meanwhile is reported. With llvmpipe's threads (the fix
    turned off) it finds Mesa's fence race in a short loop; with marl_land's context, never."""
    import shutil
    import sys

    from marl_land.bench import memcheck

    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler to build the race harness")
    loop = [sys.executable, "-c", _RENDER_LOOP, "150"]
    env_before = os.environ.get("LP_NUM_THREADS")
    os.environ["LP_NUM_THREADS"] = "1"  # what the child inherits (this process's context exists already)
    try:
        without = memcheck.run("race", [*loop, "no-fix"], tmp_path / "without")
        with_fix = memcheck.run("race", [*loop, "fix"], tmp_path / "with")
    finally:
        if env_before is None:
            os.environ.pop("LP_NUM_THREADS", None)
        else:
            os.environ["LP_NUM_THREADS"] = env_before
    assert without["exit_code"] == 0 and with_fix["exit_code"] == 0
    if not without["errors"]:
        pytest.skip("this Mesa shows no fence race even with rasterizer threads: nothing to guard against")
    assert without["errors"][memcheck.RACE_REPORT] > 0
    assert with_fix["errors"] == {}, (tmp_path / "with" / "stderr.txt").read_text()[-2000:]
