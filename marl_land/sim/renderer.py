"""Renderers: what turns a PyBullet client's scene and a camera pose into an image.

Every image in marl_land (both onboard cameras, the overview/video camera, the detector's dataset, the
calibration views) is drawn by one of three backends behind one call, :meth:`Backend.draw`:

=========  =============================================================================================
name       what draws
=========  =============================================================================================
``gl``     :mod:`marl_land.sim.gl`: PyBullet's visual shapes drawn with OpenGL (moderngl) on a headless
           EGL context, the GPU where there is one and Mesa llvmpipe otherwise; 24-bit depth, no shadow
           pass, body ids written in the same pass. The default where a context can be made.
``tiny``   PyBullet's TinyRenderer (CPU, ``getCameraImage(renderer=ER_TINY_RENDERER)``): the reference,
           and the fallback.
``egl``    PyBullet's eglRenderer plugin (``ER_BULLET_HARDWARE_OPENGL``), kept for comparison on GPUs. It
           draws a 4096x4096 shadow map on every frame; on Mesa's software rasterisers (llvmpipe) it also
           gets a 16-bit depth buffer and loses tags to z-fighting at a few metres, so it is not offered
           there (asking for it falls back to ``tiny`` with a warning). It only sees bodies created after
           it was loaded into the client, so a :class:`~marl_land.sim.world.World` loads it first.
=========  =============================================================================================

World files choose with ``renderer: auto | gl | tiny | egl``; ``auto`` is ``gl`` where an OpenGL context
can be made, else ``tiny`` with one warning line that names what to install. The environment variable
``MARL_LAND_RENDERER`` (same values) overrides the world file, e.g. to compare renderers on one experiment.

All backends share the camera model of :mod:`marl_land.sim.camera`: the projection is built from the
intrinsics and the backend's pixel sampling position (:data:`PIXEL_SAMPLE_OFFSET`), so each renders
``K [R | t]`` exactly.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import subprocess
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from typing import Literal, get_args

import numpy as np
import pybullet as p

__all__ = [
    "PIXEL_SAMPLE_OFFSET",
    "available_renderers",
    "RENDERERS",
    "Backend",
    "Lighting",
    "Renderer",
    "RendererChoice",
    "backend_for",
    "c_stdout_to_stderr",
    "client_renderer",
    "enable_egl",
    "forget_client",
    "renderer_status",
    "resolve_renderer",
    "using",
]

Renderer = Literal["gl", "tiny", "egl"]
"""A concrete backend."""
RendererChoice = Literal["auto", "gl", "tiny", "egl"]
"""What a world file (or ``MARL_LAND_RENDERER``) may ask for."""
RENDERERS: tuple[str, ...] = get_args(Renderer)

PIXEL_SAMPLE_OFFSET: dict[str, tuple[float, float]] = {
    "tiny": (0.0, 1.0),
    "egl": (0.5, 0.5),
    "gl": (0.5, 0.5),
}
"""Where each backend samples image pixel (u, v), as offsets (ox, oy) in OpenGL window coordinates
``x_w = u + ox``, ``y_w = H - v - oy`` (y up from the bottom edge). TinyRenderer tests integer positions
(``our_gl.cpp``) and then flips its rows; OpenGL shades pixel centres."""

_ENV_VAR = "MARL_LAND_RENDERER"


@dataclass(frozen=True)
class Lighting:
    """A directional light (world-frame direction towards the light; coefficients 0..1), as TinyRenderer
    shades a surface of colour ``c`` and normal ``n``: ``min(255, ambient c + (diffuse max(0, n.l) +
    specular max(0, r_z)^2) c color)`` with ``r = 2 (n.l) n - l`` (see :mod:`marl_land.sim.gl`)."""

    direction: tuple[float, float, float] = (0.3, -0.4, 1.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.6
    diffuse: float = 0.35
    specular: float = 0.05

    def kwargs(self) -> dict[str, object]:
        """The ``p.getCameraImage`` keyword arguments for this light."""
        return {
            "lightDirection": list(self.direction),
            "lightColor": list(self.color),
            "lightAmbientCoeff": self.ambient,
            "lightDiffuseCoeff": self.diffuse,
            "lightSpecularCoeff": self.specular,
        }


# ------------------------------------------------------------------------------------- choosing one
@contextlib.contextmanager
def c_stdout_to_stderr() -> Iterator[None]:
    """Send what C code prints to standard output to standard error instead, within the block.

    PyBullet's EGL plugin prints its banner and teardown with ``printf``; on standard output that would
    corrupt the CLI's ``--json`` output.
    """
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no file descriptor 1 (an embedded interpreter): nothing to protect
        yield
        return
    try:
        os.dup2(2, 1)
        yield
    finally:
        try:
            import ctypes

            ctypes.CDLL(None).fflush(None)  # C's buffered output goes out while fd 1 still points at stderr
        except (OSError, AttributeError):
            pass
        os.dup2(saved, 1)
        os.close(saved)


def _check_choice(name: str, where: str) -> str:
    if name not in ("auto", *RENDERERS):
        raise ValueError(f"{where} must be one of auto, {', '.join(RENDERERS)}; got {name!r}")
    return name


_AUTO_WARNED: set[str] = set()


def resolve_renderer(choice: str = "auto") -> Renderer:
    """The backend a choice means here: ``MARL_LAND_RENDERER`` if set, then ``choice``; ``auto`` is ``gl``
    where an OpenGL context can be made, else ``tiny`` (with one warning per process naming what to install).

    Raises:
        ValueError: an unknown name, or ``gl`` asked for by name where no OpenGL context can be made (the
            message names the field or variable and says why).
    """
    env = os.environ.get(_ENV_VAR, "").strip()
    where = _ENV_VAR if env else "renderer"
    choice = _check_choice(env or choice, where)
    if choice in ("tiny", "egl"):
        return choice  # type: ignore[return-value]
    from marl_land.sim.gl import gl_available

    ok, why = gl_available()
    if ok:
        return "gl"
    if choice == "gl":
        # Asked for by name: a clear error now, not a traceback from the first frame.
        raise ValueError(f"{where}: gl cannot run here ({why}); use auto or tiny")
    if why not in _AUTO_WARNED:
        _AUTO_WARNED.add(why)
        warnings.warn(f"renderer auto: using TinyRenderer (slow) because {why}", RuntimeWarning, stacklevel=2)
    return "tiny"


@contextlib.contextmanager
def using(renderer: str | None) -> Iterator[None]:
    """Within the block (and in processes started from it), every world renders with ``renderer``
    (sets ``MARL_LAND_RENDERER``; None leaves it as it is)."""
    if renderer is None:
        yield
        return
    _check_choice(renderer, "renderer")
    before = os.environ.get(_ENV_VAR)
    os.environ[_ENV_VAR] = renderer
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(_ENV_VAR, None)
        else:
            os.environ[_ENV_VAR] = before


def available_renderers() -> list[Renderer]:
    """The backends that can draw in this process: ``gl`` where a context can be made, ``tiny`` always,
    ``egl`` where PyBullet's plugin starts."""
    from marl_land.sim.gl import gl_available

    out: list[Renderer] = ["gl"] if gl_available()[0] else []
    out.append("tiny")
    if _egl_probe()[0]:
        out.append("egl")
    return out


def renderer_status() -> dict[str, object]:
    """What ``auto`` picks here and why, and what the OpenGL context is (for ``marl-land renderer``)."""
    from marl_land.sim.gl import gl_available, gl_info

    ok, why = gl_available()
    status: dict[str, object] = {"gl_available": ok}
    if ok:
        status["gl"] = gl_info()
    else:
        status["gl_unavailable_because"] = why
    egl_ok, egl_why = _egl_probe()
    status["egl_plugin_available"] = egl_ok
    if not egl_ok:
        status["egl_unavailable_because"] = egl_why
    env = os.environ.get(_ENV_VAR, "").strip()
    status["override"] = env or None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            status["auto"] = resolve_renderer("auto")  # MARL_LAND_RENDERER, when set, decides
        except ValueError as exc:
            status["auto"] = None
            status["override_error"] = str(exc)
    return status


# ---------------------------------------------------------------------------------------------- EGL
_EGL_PROBE = """
import importlib.util, sys
import pybullet as p
spec = importlib.util.find_spec("eglRenderer")
if spec is None or spec.origin is None:
    sys.exit(2)
client = p.connect(p.DIRECT)
plugin = p.loadPlugin(spec.origin, "_eglRendererPlugin", physicsClientId=client)
p.getCameraImage(8, 8, renderer=p.ER_BULLET_HARDWARE_OPENGL, physicsClientId=client)
sys.exit(0 if plugin >= 0 else 3)
"""

# Clients with the EGL plugin loaded: client id -> plugin id.
_EGL_PLUGINS: dict[int, int] = {}
# Clients already warned that EGL is unavailable (warn once per client).
_EGL_WARNED: set[int] = set()


@cache
def _egl_probe() -> tuple[bool, str]:
    """Try the EGL plugin once per process in a child process: on failure the plugin calls exit()."""
    if importlib.util.find_spec("eglRenderer") is None:
        return False, "PyBullet's eglRenderer module is not installed"
    try:
        res = subprocess.run(
            [sys.executable, "-c", _EGL_PROBE], capture_output=True, text=True, timeout=120, check=False
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"the EGL probe process failed ({exc})"
    if res.returncode != 0:
        tail = (res.stderr or res.stdout).strip().splitlines()[-1:] or ["no output"]
        return False, f"the eglRenderer plugin failed to start (exit {res.returncode}: {tail[0]})"
    # The plugin prints the OpenGL renderer it got. On Mesa's software rasterisers its depth buffer has 16
    # bits: with near = 0.05 m, tags 1 mm proud of their board vanish at ~3 m (the paper lab's board from
    # Level II's start), and it draws a 4096x4096 shadow map every frame. It is not offered there.
    gl_renderer = next((ln for ln in res.stdout.splitlines() if ln.startswith("GL_RENDERER=")), "")
    if any(sw in gl_renderer.lower() for sw in ("llvmpipe", "softpipe", "swrast")):
        name = gl_renderer.split("=", 1)[1]
        return False, (
            f"PyBullet's EGL plugin runs on a software rasteriser here ({name}), where its 16-bit depth "
            "buffer loses tags in front of their boards; use renderer gl"
        )
    return True, ""


def _load_egl(client: int) -> tuple[bool, str]:
    if client in _EGL_PLUGINS:
        return True, ""
    ok, why = _egl_probe()
    if not ok:
        return False, why
    bodies = p.getNumBodies(physicsClientId=client)
    if bodies:
        # The plugin registers visual shapes as they are created: earlier ones would never be drawn.
        return False, f"the client already holds {bodies} bodies, which the plugin would never draw"
    origin = importlib.util.find_spec("eglRenderer").origin  # type: ignore[union-attr]
    from marl_land.sim.gl import rasterize_in_calling_thread

    rasterize_in_calling_thread()  # the plugin's context too, should it ever run on llvmpipe
    with c_stdout_to_stderr():
        plugin = p.loadPlugin(origin, "_eglRendererPlugin", physicsClientId=client)
    if plugin < 0:
        return False, f"p.loadPlugin returned {plugin}"
    _EGL_PLUGINS[client] = plugin
    return True, ""


def enable_egl(client: int) -> bool:
    """Load PyBullet's eglRenderer plugin into ``client``, before any body is created in it.

    The plugin is first tried in a child process (once per process), because on failure it terminates
    the process that loaded it. Afterwards every ``getCameraImage`` of the client renders through EGL,
    whatever ``renderer`` flag it passes.

    Returns:
        True if the plugin is (already) loaded; False, with a ``RuntimeWarning``, if EGL is unavailable or
        the client already holds bodies (the plugin would not draw them).
    """
    ok, why = _load_egl(client)
    if not ok:
        warnings.warn(f"EGL rendering unavailable: {why}", RuntimeWarning, stacklevel=2)
    return ok


def client_renderer(client: int) -> Renderer:
    """``"egl"`` if :func:`enable_egl` succeeded for ``client`` (then every PyBullet render of it is EGL),
    else ``"tiny"``: what ``p.getCameraImage`` draws with in this client."""
    return "egl" if client in _EGL_PLUGINS else "tiny"


# ------------------------------------------------------------------------------------------ backends
class Backend:
    """One backend drawing one PyBullet client.

    Attributes:
        name: The backend actually drawing (``"gl"``, ``"tiny"`` or ``"egl"``).
        client: The PyBullet client.
    """

    name: Renderer

    def __init__(self, client: int) -> None:
        self.client = int(client)

    def draw(
        self,
        width: int,
        height: int,
        view: tuple[float, ...],
        projection: tuple[float, ...],
        lighting: Lighting | None,
        segmentation: bool = False,
        depth: bool = False,
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Draw the client's scene.

        Args:
            width, height: Image size, pixels.
            view: OpenGL view matrix, 16 floats column-major (see :func:`marl_land.sim.camera.view_matrix`).
            projection: OpenGL projection matrix for THIS backend's pixel sampling, 16 floats column-major
                (see :func:`marl_land.sim.camera.projection_matrix`).
            lighting: The light; None: PyBullet's default for ``tiny`` and ``egl``, ``Lighting()`` for
                ``gl``.
            segmentation: Also return the body id seen at each pixel (int32 HxW, -1: none).
            depth: Also return the depth buffer (float32 HxW in [0, 1], OpenGL window depth; 1: nothing).

        Returns:
            ``(rgb, ids, depth)``: uint8 HxWx3 RGB with row 0 at the top (it may be a read-only view), and
            the optional buffers (None unless asked for).
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release what the backend holds for its client."""


class PyBulletBackend(Backend):
    """``getCameraImage`` with TinyRenderer (``tiny``) or, once the client has the plugin, EGL (``egl``)."""

    def __init__(self, client: int, name: Literal["tiny", "egl"]) -> None:
        super().__init__(client)
        self.name = name
        self._flag = p.ER_TINY_RENDERER if name == "tiny" else p.ER_BULLET_HARDWARE_OPENGL

    def draw(self, width, height, view, projection, lighting, segmentation=False, depth=False):  # noqa: D102
        light = {} if lighting is None else lighting.kwargs()
        guard = c_stdout_to_stderr() if self.name == "egl" else contextlib.nullcontext()
        with guard:
            _, _, rgba, zbuf, seg = p.getCameraImage(
                width,
                height,
                viewMatrix=view,
                projectionMatrix=projection,
                renderer=self._flag,
                flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX
                if segmentation
                else p.ER_NO_SEGMENTATION_MASK,
                physicsClientId=self.client,
                **light,
            )
        # A numpy array when PyBullet was built with numpy, a flat list otherwise.
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
        mask = None
        if segmentation:
            raw = np.asarray(seg, dtype=np.int64).reshape(height, width)
            # PyBullet packs objectUid + ((linkIndex + 1) << 24); -1 where nothing was hit.
            mask = np.where(raw < 0, -1, raw & ((1 << 24) - 1)).astype(np.int32)
        z = np.asarray(zbuf, dtype=np.float32).reshape(height, width) if depth else None
        return rgb, mask, z


class GLBackend(Backend):
    """:class:`marl_land.sim.gl.GLScene` for the client (one OpenGL context per process)."""

    name = "gl"

    def __init__(self, client: int) -> None:
        super().__init__(client)
        from marl_land.sim.gl import GLScene

        self.scene = GLScene(client)
        self._default_light = Lighting()

    def draw(self, width, height, view, projection, lighting, segmentation=False, depth=False):  # noqa: D102
        light = lighting or self._default_light
        V = np.asarray(view, np.float64).reshape(4, 4, order="F")
        P = np.asarray(projection, np.float64).reshape(4, 4, order="F")
        # Flip y: framebuffer row 0 becomes the image's top row, so the read-back needs no flip.
        P = np.diag([1.0, -1.0, 1.0, 1.0]) @ P
        return self.scene.render(
            V,
            P,
            width,
            height,
            light.direction,
            light.color,
            (light.ambient, light.diffuse, light.specular),
            segmentation=segmentation,
            depth=depth,
        )

    def close(self) -> None:  # noqa: D102
        self.scene.release()


_BACKENDS: dict[tuple[int, str], Backend] = {}


def backend_for(client: int, renderer: Renderer) -> Backend:
    """The backend drawing ``client`` with ``renderer`` (made once per client and reused).

    ``egl`` loads the plugin (which must happen before the client holds bodies) and falls back to ``tiny``
    with one warning per client when it cannot; a client with the plugin draws ``tiny`` with EGL too.
    Raises :class:`marl_land.sim.gl.GLUnavailable` for ``gl`` without an OpenGL context.
    """
    if renderer not in RENDERERS:
        raise ValueError(f"renderer must be one of {', '.join(RENDERERS)}; got {renderer!r}")
    client = int(client)
    if renderer == "egl":
        ok, why = _load_egl(client)
        if not ok and client not in _EGL_WARNED:
            _EGL_WARNED.add(client)
            warnings.warn(
                f"EGL unavailable for client {client} ({why}); rendering with TinyRenderer",
                RuntimeWarning,
                stacklevel=3,
            )
    if renderer != "gl":
        renderer = client_renderer(client)
    key = (client, renderer)
    if key not in _BACKENDS:
        _BACKENDS[key] = GLBackend(client) if renderer == "gl" else PyBulletBackend(client, renderer)
    return _BACKENDS[key]


def forget_client(client: int) -> None:
    """Forget what this module keeps for ``client``; call after ``p.disconnect(client)`` (PyBullet reuses
    client ids for later connections)."""
    for key in [k for k in _BACKENDS if k[0] == client]:
        _BACKENDS.pop(key).close()
    _EGL_PLUGINS.pop(client, None)
    _EGL_WARNED.discard(client)
