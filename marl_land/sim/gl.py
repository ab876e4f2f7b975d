"""The ``gl`` renderer: PyBullet's own visual shapes drawn with OpenGL (moderngl) on a headless EGL context.

PyBullet owns the scene; this module only draws it. Each :class:`GLScene` mirrors one PyBullet client: on
every frame it reads the visual shapes (``p.getVisualShapeData``: geometry, size, local frame, colour) and
the link poses (``p.getBasePositionAndOrientation`` / ``p.getLinkState``), so bodies created, moved,
recoloured or removed after the scene was first drawn appear as they are. Meshes are read from the OBJ
files PyBullet loaded (with their MTL ``Kd`` colour and ``map_Kd`` texture), primitives are tessellated
(:mod:`marl_land.sim.meshes`). Reading the shapes of a 13-body scene costs ~0.04 ms, so nothing is cached
across frames but GPU buffers.

Why by hand: PyBullet's EGL plugin renders a 4096x4096 shadow map on every ``getCameraImage`` (bullet3's
``GLInstancingRenderer.cpp``, not switchable from a DIRECT client) and gets a 16-bit depth buffer on Mesa
llvmpipe; pyrender and similar libraries do not read PyBullet scenes. This renderer has no shadow pass, a
24-bit depth buffer, and writes the body id of each pixel in the same pass as its colour.

Shading reproduces PyBullet's TinyRenderer (bullet3 ``examples/TinyRenderer/TinyRenderer.cpp``), so that
images and the detector trained on them stay comparable: ``c = texture * rgba`` (truncated to 8 bits),
``out = min(255, int(ka c + (kd max(0, n.l) + ks max(0, r_z)^2) c light))``, with ``n`` the world-frame
normal, ``l`` the world-frame unit direction towards the light and ``r = 2 (n.l) n - l`` (TinyRenderer takes
the world z of the reflection, not its view-space z, and an exponent of 2 for shapes without a specular map,
which PyBullet's never have; measured against it in tests/sim/test_gl.py). Back faces are culled; alpha is
not blended. Cylinders carry PyBullet's hull normals, ``normalize(position)`` at every vertex (see
:func:`marl_land.sim.meshes.cylinder`), as TinyRenderer draws them; boxes have flat faces in both. The one
difference left: textures are sampled trilinearly (anisotropic) with mipmaps when minified (a camera pixel
integrates over its footprint) and nearest when magnified (printed edges stay sharp), where TinyRenderer
samples the nearest texel always, so tags far away alias less.

Geometry: pixel (u, v) is shaded at its centre, OpenGL window coordinates (u + 0.5, v + 0.5) with the
framebuffer's rows in image order (the projection flips y, so no row flip is needed on read-back); see
:func:`marl_land.sim.camera.projection_matrix`.

One OpenGL context per process (:func:`gl_context`), shared by every scene, camera and environment of the
process and kept across resets; it is made on first use. On a machine without a GPU it is Mesa's
llvmpipe (Debian: ``libegl1 libegl-mesa0 libgl1-mesa-dri``); with a GPU and its driver, the same code runs
on the GPU.

llvmpipe rasterises in the thread that draws (:func:`rasterize_in_calling_thread`: ``LP_NUM_THREADS=0``,
set before the context is made). With rasterizer threads, Mesa frees a finished frame's fence while the
rasterizer thread that signalled it is still releasing the fence's mutex: the main thread polls the
fence's count without its lock (``lp_fence_signalled``), sees it complete and frees it, and the rasterizer's
``pthread_mutex_unlock`` then writes into the freed 112-byte block (valgrind: "Invalid write of size 4 ...
16 bytes inside a block of size 112 free'd", in ``pthread_mutex_unlock`` on a ``llvmpipe-0`` thread). The
window is a few instructions wide, so it opens when the machine is loaded; the freed block is usually
in glibc's tcache or a fastbin, where the write is harmless, and now and then in a small bin, whose
list it breaks: a later ``malloc`` anywhere in the process crashes (in pupil-apriltags' ``detect``,
OpenCV's PnP, PyBullet, Mesa itself). Rendering in the calling thread costs nothing here: every frame is
read back at once, so the caller waited for the rasterizer anyway (``marl-land bench render``: 1.72 /
4.92 ms per frame with ``LP_NUM_THREADS=0``, 1.64 / 5.10 with 1, 1.73 / 5.07 with 2).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pybullet as p

from marl_land.sim import meshes

__all__ = [
    "LLVMPIPE_THREADS_VAR",
    "GLScene",
    "GLUnavailable",
    "gl_available",
    "gl_context",
    "gl_info",
    "rasterize_in_calling_thread",
]

# Vertex layout of every mesh: position (3), normal (3), texture coordinate (2), float32.
_VERTEX_FORMAT = "3f 3f 2f"

# One draw call per mesh: the shapes that share a mesh (every box, every cylinder) are its instances, each
# with its own matrices, colour and body id (per-instance attributes), so a frame costs a few draw calls.
_VERTEX_SHADER = """
#version 330
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in mat4 in_mvp;
in mat3 in_normal_matrix;
in vec4 in_color;
in int in_body;
out vec3 v_normal;
out vec2 v_uv;
flat out vec4 v_color;
flat out int v_body;
void main() {
    gl_Position = in_mvp * vec4(in_position, 1.0);
    v_normal = in_normal_matrix * in_normal;
    v_uv = in_uv;
    v_color = in_color;
    v_body = in_body;
}
"""
# Per-instance data, interleaved: column-major 4x4 MVP, column-major 3x3 normal matrix, rgba, body id.
_INSTANCE = np.dtype([("mvp", "<f4", 16), ("normal", "<f4", 9), ("color", "<f4", 4), ("body", "<i4")])
_INSTANCE_FORMAT = "16f 9f 4f 1i/i"

# Compiled in four variants (textured or not, body ids or not): llvmpipe runs every instruction of a
# fragment shader on every covered pixel, so the floor should not pay for texture sampling.
_FRAGMENT_SHADER = """
uniform sampler2D diffuse_map;
uniform vec3 light_dir;    // world frame, towards the light, unit
uniform vec3 light_color;
uniform vec3 coefficients; // ambient, diffuse, specular
in vec3 v_normal;
in vec2 v_uv;
flat in vec4 v_color;      // rgba of the shape
flat in int v_body;
layout(location = 0) out vec4 out_color;
#ifdef IDS
layout(location = 1) out int out_id;
#endif
void main() {
    vec3 n = normalize(v_normal);
    float ndotl = dot(n, light_dir);
    // TinyRenderer works in 8-bit integers: the texel times the colour is truncated, then the shaded value.
#ifdef TEXTURED
    vec3 c = floor(floor(texture(diffuse_map, v_uv).rgb * 255.0 + 0.5) * v_color.rgb);
#else
    vec3 c = floor(255.0 * v_color.rgb);
#endif
    // TinyRenderer's specular term: the world-frame z of the reflected light direction, squared (its
    // specular exponent is 2 for shapes without a specular map, which PyBullet's shapes never have).
    float rz = max(normalize(n * (2.0 * ndotl) - light_dir).z, 0.0);
    float lit = coefficients.y * max(ndotl, 0.0) + coefficients.z * rz * rz;
    out_color = vec4(min(floor(coefficients.x * c + lit * c * light_color), vec3(255.0)) / 255.0, 1.0);
#ifdef IDS
    out_id = v_body + 1;
#endif
}
"""


class GLUnavailable(RuntimeError):
    """No OpenGL context can be made in this process (the message says why and what to install)."""


_INSTALL_HINT = (
    "install moderngl (pip install moderngl) and, on Debian/Ubuntu, the EGL and Mesa libraries "
    "(apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri)"
)


LLVMPIPE_THREADS_VAR = "LP_NUM_THREADS"
"""Mesa llvmpipe's rasterizer thread count, read when a context's screen is made (0: the drawing thread)."""
_THREADS_WARNED: set[str] = set()


def rasterize_in_calling_thread() -> None:
    """Set ``LP_NUM_THREADS=0`` for the OpenGL contexts this process makes from now on, so that Mesa's
    llvmpipe rasterises in the thread that draws, with no rasterizer thread to race with (module
    docstring). A value the user set is replaced, with one warning per value. Drivers other than
    llvmpipe (a GPU's) do not read the variable."""
    value = os.environ.get(LLVMPIPE_THREADS_VAR, "")
    if value.strip() not in ("", "0") and value not in _THREADS_WARNED:
        _THREADS_WARNED.add(value)
        warnings.warn(
            f"{LLVMPIPE_THREADS_VAR}={value} replaced by 0: Mesa llvmpipe's rasterizer threads free a "
            "frame's fence while still writing to it, which corrupts the heap (marl_land.sim.gl)",
            RuntimeWarning,
            stacklevel=2,
        )
    os.environ[LLVMPIPE_THREADS_VAR] = "0"


@cache
def _context_or_error() -> tuple[Any, str]:
    """Make the process's context once; ``(context, "")`` or ``(None, why)``."""
    if os.environ.get("MARL_LAND_NO_GL"):
        return None, "disabled by MARL_LAND_NO_GL"
    try:
        import moderngl
    except ImportError:
        return None, f"moderngl is not installed; {_INSTALL_HINT}"
    rasterize_in_calling_thread()
    try:
        # moderngl's stub types each **settings value as a dict; the backend setting is a string.
        ctx = moderngl.create_context(standalone=True, backend="egl")  # type: ignore[arg-type]
    except Exception as exc:  # glcontext raises plain Exceptions with the EGL error text
        return None, f"no EGL context ({str(exc).strip() or type(exc).__name__}); {_INSTALL_HINT}"
    if ctx.version_code < 330:
        return None, f"OpenGL {ctx.version_code} is too old (3.3 needed)"
    return ctx, ""


def gl_available() -> tuple[bool, str]:
    """Whether :func:`gl_context` can make a context here, and if not, why (one line)."""
    ctx, why = _context_or_error()
    return ctx is not None, why


def gl_context() -> Any:
    """The process's moderngl context (made on first call). Raises :class:`GLUnavailable`."""
    ctx, why = _context_or_error()
    if ctx is None:
        raise GLUnavailable(f"the gl renderer is unavailable: {why}")
    return ctx


def gl_info() -> dict[str, str]:
    """Vendor, renderer and version strings of the context (e.g. ``llvmpipe`` on a CPU-only machine)."""
    ctx = gl_context()
    with ctx:
        info = ctx.info
    return {k: str(info[f"GL_{k.upper()}"]) for k in ("vendor", "renderer", "version")}


# ------------------------------------------------------------------------------------------- scene
@dataclass
class _Drawable:
    """One part of a shape: its vertex buffer (and a vertex array per program), colour and texture."""

    vbo: Any
    texture: Any | None
    kd: tuple[float, float, float]
    vaos: dict[bool, Any]
    instances: Any = None  # the per-instance buffer (grown as needed)
    capacity: int = 0
    position_normals: bool = False  # the normal attribute holds positions (see meshes.cylinder)


@dataclass
class _Item:
    """One drawable of one visual shape of a body: where it sits on its link, and its colour."""

    body: int
    link: int
    drawable: _Drawable
    local: np.ndarray  # 4x4 link-from-shape, scale included
    normal: np.ndarray  # 3x3 normal matrix of ``local``
    color: tuple[float, float, float, float]


class _Resources:
    """GPU objects shared by every scene of the process: programs, one buffer per primitive size and per
    mesh part, one texture per image file."""

    def __init__(self, ctx: Any) -> None:
        self.ctx = ctx
        with ctx:
            self._build()

    def _build(self) -> None:
        ctx = self.ctx
        # (textured, ids) -> program
        self.programs: dict[tuple[bool, bool], Any] = {}
        for textured in (False, True):
            for ids in (False, True):
                defines = "".join(
                    f"#define {name}\n" for name, on in (("TEXTURED", textured), ("IDS", ids)) if on
                )
                prog = ctx.program(
                    vertex_shader=_VERTEX_SHADER,
                    fragment_shader="#version 330\n" + defines + _FRAGMENT_SHADER,
                )
                if textured:
                    prog["diffuse_map"].value = 0
                self.programs[(textured, ids)] = prog
        self._meshes: dict[Any, list[_Drawable]] = {}
        self._textures: dict[Path, Any] = {}
        self._unit_box = [self._drawable(meshes.box(), None, (1.0, 1.0, 1.0))]

    def _drawable(
        self,
        vertices: np.ndarray,
        texture: Any | None,
        kd: tuple[float, float, float],
        position_normals: bool = False,
    ) -> _Drawable:
        vbo = self.ctx.buffer(np.ascontiguousarray(vertices, np.float32).tobytes())
        return _Drawable(vbo, texture, kd, {}, position_normals=position_normals)

    def vao(self, d: _Drawable, ids: bool, instances: int) -> Any:
        """The vertex array of ``d`` for the program with (or without) body ids, with room for
        ``instances`` instances in its per-instance buffer."""
        if instances > d.capacity:
            # A new, larger buffer: the vertex arrays bound to the old one go with it.
            for vao in d.vaos.values():
                vao.release()
            d.vaos.clear()
            if d.instances is not None:
                d.instances.release()
            d.capacity = max(instances, 2 * d.capacity, 4)
            d.instances = self.ctx.buffer(reserve=d.capacity * _INSTANCE.itemsize, dynamic=True)
        if ids not in d.vaos:
            prog = self.programs[(d.texture is not None, ids)]
            # The untextured programs have no in_uv (the compiler removes it): bind what the program reads.
            names = [n for n in ("in_position", "in_normal", "in_uv") if n in prog]
            fmt = _VERTEX_FORMAT if "in_uv" in names else "3f 3f 2x4"
            per = ["in_mvp", "in_normal_matrix", "in_color", "in_body"]
            inst_fmt = _INSTANCE_FORMAT if "in_body" in prog else "16f 9f 4f 4x/i"
            per = [n for n in per if n in prog]
            d.vaos[ids] = self.ctx.vertex_array(
                prog, [(d.vbo, fmt, *names), (d.instances, inst_fmt, *per)], mode=self.ctx.TRIANGLES
            )
        return d.vaos[ids]

    def texture(self, path: Path) -> Any:
        if path not in self._textures:
            image = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if image is None:
                raise ValueError(f"gl renderer: cannot read texture {path}")
            rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
            # OpenGL's first row is v = 0, the image's bottom row (as OBJ UVs and both PyBullet renderers).
            tex = self.ctx.texture((rgb.shape[1], rgb.shape[0]), 3, np.ascontiguousarray(rgb[::-1]).tobytes())
            tex.build_mipmaps()
            import moderngl

            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.NEAREST)
            tex.anisotropy = 16.0  # oblique views (the board from the side) stay sharp along the tag
            tex.repeat_x = tex.repeat_y = False
            self._textures[path] = tex
        return self._textures[path]

    def shape(self, geom: int, dims: tuple[float, ...], mesh_file: str) -> tuple[list[_Drawable], np.ndarray]:
        """Drawables of one visual shape and the scale to apply to them (3,)."""
        if geom == p.GEOM_BOX:
            return self._unit_box, np.asarray(dims[:3], np.float64)
        if geom == p.GEOM_MESH:
            key: Any = ("mesh", mesh_file)
            if key not in self._meshes:
                self._meshes[key] = [
                    self._drawable(
                        part.vertices, self.texture(part.texture) if part.texture else None, part.kd
                    )
                    for part in meshes.read_obj(mesh_file)
                ]
            return self._meshes[key], np.asarray(dims[:3], np.float64)
        # Cylinders and spheres are unit meshes scaled per shape (their normals stay exact under the
        # normal matrix), so a scene with shapes of many sizes (the detector's distractors) holds one buffer.
        if geom == p.GEOM_CYLINDER:
            if "unit_cylinder" not in self._meshes:
                self._meshes["unit_cylinder"] = [
                    self._drawable(
                        meshes.outward(meshes.cylinder(1.0, 1.0)), None, (1.0,) * 3, position_normals=True
                    )
                ]
            r, length = float(dims[1]), float(dims[0])
            return self._meshes["unit_cylinder"], np.array([r, r, length])
        if geom == p.GEOM_SPHERE:
            if "unit_sphere" not in self._meshes:
                sphere = meshes.sphere_points(1.0, 0.0, 16, meshes.CYLINDER_STEPS, None)
                self._meshes["unit_sphere"] = [self._drawable(meshes.outward(sphere), None, (1.0,) * 3)]
            return self._meshes["unit_sphere"], np.full(3, float(dims[0]))
        # Capsules do not scale (their caps are round): one buffer per size, rounded so that float noise
        # does not grow a new buffer every frame.
        key = (geom, tuple(round(float(d), 6) for d in dims[:2]))
        if key not in self._meshes:
            if geom == p.GEOM_CAPSULE:
                vertices = meshes.capsule(dims[1], dims[0])
            elif geom == p.GEOM_PLANE:
                vertices = meshes.plane()
            else:
                raise ValueError(f"gl renderer: unsupported PyBullet visual geometry type {geom}")
            self._meshes[key] = [self._drawable(meshes.outward(vertices), None, (1.0, 1.0, 1.0))]
        return self._meshes[key], np.ones(3)


@cache
def _resources() -> _Resources:
    return _Resources(gl_context())


def _pose(position: tuple[float, ...], quaternion: tuple[float, ...]) -> np.ndarray:
    """4x4 pose from a position and a unit quaternion (x, y, z, w), built in one array (runs per link and
    frame)."""
    x, y, z, w = quaternion
    px, py, pz = position
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), px],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), py],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), pz],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


class GLScene:
    """OpenGL mirror of one PyBullet client's visual shapes.

    Args:
        client: PyBullet physics client id.
    """

    def __init__(self, client: int) -> None:
        self.client = int(client)
        self.res = _resources()
        self.ctx = self.res.ctx
        self._fbos: dict[tuple[int, int], tuple[Any, ...]] = {}
        # body id -> (the shapes PyBullet reported, their draw items)
        self._bodies: dict[int, tuple[tuple, list[_Item]]] = {}

    def _framebuffer(self, width: int, height: int) -> tuple[Any, ...]:
        """(plain, with ids, colour, ids, depth) for one image size.

        Two framebuffers over shared buffers: a frame without a mask does not write ids, and clears take
        one value for every attachment (as float bits), so ids are cleared to 0 through the one with ids
        and the colour to white through the plain one.
        """
        if (width, height) not in self._fbos:
            color = self.ctx.renderbuffer((width, height), 4)
            ids = self.ctx.renderbuffer((width, height), 1, dtype="i4")
            depth = self.ctx.depth_texture((width, height))
            plain = self.ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
            with_ids = self.ctx.framebuffer(color_attachments=[color, ids], depth_attachment=depth)
            self._fbos[(width, height)] = (plain, with_ids, color, ids, depth)
        return self._fbos[(width, height)]

    def _items(self, body: int, shapes: tuple) -> list[_Item]:
        """The draw items of one body's visual shapes (cached while PyBullet reports the same shapes)."""
        cached = self._bodies.get(body)
        if cached is not None and cached[0] == shapes:
            return cached[1]
        items = []
        for s in shapes:
            link, geom, dims, mesh, local_pos, local_orn, rgba = s[1], s[2], s[3], s[4], s[5], s[6], s[7]
            if rgba[3] == 0.0:
                continue  # TinyRenderer discards zero-alpha shapes
            drawables, scale = self.res.shape(geom, dims, mesh.decode() if isinstance(mesh, bytes) else mesh)
            L = _pose(local_pos, local_orn)
            local = L.copy()
            local[:3, :3] = L[:3, :3] * scale
            normal = L[:3, :3] / np.where(scale == 0, 1.0, scale)  # (R S)^-T = R S^-1 for diagonal S
            for d in drawables:
                # R S for a mesh whose "normals" are positions (see meshes.cylinder).
                n = local[:3, :3] if d.position_normals else normal
                color = (rgba[0] * d.kd[0], rgba[1] * d.kd[1], rgba[2] * d.kd[2], rgba[3])
                items.append(_Item(body, link, d, local, n, color))
        self._bodies[body] = (shapes, items)
        return items

    def _frame_items(self) -> tuple[list[_Item], np.ndarray]:
        """Every visible draw item now, and the world pose (4x4) of each item's link, stacked (N, 4, 4)."""
        c = self.client
        items: list[_Item] = []
        poses: list[np.ndarray] = []
        bodies = [p.getBodyUniqueId(i, physicsClientId=c) for i in range(p.getNumBodies(physicsClientId=c))]
        for body in bodies:
            shapes = p.getVisualShapeData(body, physicsClientId=c)
            if not shapes:
                continue
            body_items = self._items(body, shapes)
            links: dict[int, np.ndarray] = {}
            for item in body_items:
                if item.link not in links:
                    if item.link < 0:
                        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
                    else:
                        # The link's centre-of-mass frame: local visual frames are relative to it.
                        state = p.getLinkState(body, item.link, computeForwardKinematics=1, physicsClientId=c)
                        pos, orn = state[:2]
                    links[item.link] = _pose(pos, orn)
                poses.append(links[item.link])
            items.extend(body_items)
        if len(self._bodies) > len(bodies):  # removed bodies
            alive = set(bodies)
            self._bodies = {k: v for k, v in self._bodies.items() if k in alive}
        return items, (np.stack(poses) if poses else np.zeros((0, 4, 4)))

    def render(
        self,
        view: np.ndarray,
        projection: np.ndarray,
        width: int,
        height: int,
        light_dir: tuple[float, float, float],
        light_color: tuple[float, float, float],
        coefficients: tuple[float, float, float],
        segmentation: bool = False,
        depth: bool = False,
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Draw the scene.

        Args:
            view: 4x4 OpenGL view matrix (world to eye).
            projection: 4x4 OpenGL projection matrix whose y is flipped (row 0 of the framebuffer is the
                image's top row).
            width, height: Image size, pixels.
            light_dir: World-frame direction towards the light (normalised here).
            light_color: Light colour, 0..1 per channel.
            coefficients: Ambient, diffuse and specular coefficients.
            segmentation: Also return the body id of each pixel (int32, -1: none).
            depth: Also return the depth buffer (float32 in [0, 1], 1: nothing).

        Returns:
            ``(rgb, ids, depth)``: HxWx3 uint8 RGB (row 0 at the top), and the optional buffers.
        """
        # Make the context current for the frame: PyBullet's EGL plugin, loaded into another client of
        # the same process, makes its own context current and would receive these calls.
        with self.ctx:
            plain, with_ids, _, _, depth_tex = self._framebuffer(width, height)
            ctx = self.ctx
            ctx.enable(ctx.DEPTH_TEST | ctx.CULL_FACE)
            # The y flip in the projection mirrors the winding: counter-clockwise faces appear clockwise.
            ctx.front_face = "cw"
            ctx.cull_face = "back"
            if segmentation:
                with_ids.clear(0.0, 0.0, 0.0, 0.0)  # ids 0: no body (ids are stored as body id + 1)
            plain.clear(1.0, 1.0, 1.0, 1.0, depth=1.0)  # TinyRenderer's background is white
            fbo = with_ids if segmentation else plain
            fbo.use()
            # After use(): moderngl's viewport belongs to the bound framebuffer, and cameras of another size
            # share the context (setting it before binding would resize the previous camera's framebuffer).
            fbo.viewport = (0, 0, width, height)
            light = np.asarray(light_dir, np.float64)
            ld = tuple(light / (np.linalg.norm(light) or 1.0))
            lc = tuple(float(x) for x in light_color)
            co = tuple(float(x) for x in coefficients)
            for textured in (False, True):
                prog = self.res.programs[(textured, segmentation)]
                prog["light_dir"].value = ld
                prog["light_color"].value = lc
                prog["coefficients"].value = co
            items, link_poses = self._frame_items()
            if items:
                data = np.empty(len(items), _INSTANCE)
                world = link_poses @ np.stack([it.local for it in items])
                data["mvp"] = ((projection @ view) @ world).transpose(0, 2, 1).reshape(-1, 16)  # column-major
                normals = link_poses[:, :3, :3] @ np.stack([it.normal for it in items])
                data["normal"] = normals.transpose(0, 2, 1).reshape(-1, 9)
                data["color"] = [it.color for it in items]
                data["body"] = [it.body for it in items]
                groups: dict[int, list[int]] = {}
                for k, item in enumerate(items):
                    groups.setdefault(id(item.drawable), []).append(k)
                for members in groups.values():
                    d = items[members[0]].drawable
                    vao = self.res.vao(d, segmentation, len(members))
                    d.instances.write(data[members].tobytes())
                    if d.texture is not None:
                        d.texture.use(0)
                    vao.render(instances=len(members))
            # RGBA is Mesa's fast read path (RGB converts pixel by pixel: ~0.25 ms more at 480x360).
            rgba = np.frombuffer(fbo.read(components=4, attachment=0, alignment=1), np.uint8)
            # cv2 drops the alpha channel with SIMD: numpy's strided 4-to-3 copy took 20x as long (5.2 against
            # 0.21 ms at 480x360, one thread each), more than the draw itself on llvmpipe.
            rgb = cv2.cvtColor(rgba.reshape(height, width, 4), cv2.COLOR_RGBA2RGB)
            mask = None
            if segmentation:
                raw = np.frombuffer(fbo.read(components=1, attachment=1, dtype="i4", alignment=1), np.int32)
                mask = raw.reshape(height, width) - 1
            z = None
            if depth:
                z = np.frombuffer(depth_tex.read(alignment=1), np.float32).reshape(height, width)
            return rgb, mask, z

    def release(self) -> None:
        """Free the framebuffers of this scene (meshes and textures stay shared in the process)."""
        with self.ctx:
            for objects in self._fbos.values():
                for obj in objects:
                    obj.release()
        self._fbos.clear()
