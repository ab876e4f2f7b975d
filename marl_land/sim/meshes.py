"""Triangle meshes of PyBullet's visual shapes, for the ``gl`` renderer (:mod:`marl_land.sim.gl`).

Primitives are tessellated as PyBullet's TinyRenderer draws them (cylinders and capsules with
:data:`CYLINDER_STEPS` steps and its hull normals), meshes are read from the OBJ files PyBullet loaded with
their MTL ``Kd`` colour and ``map_Kd`` texture. Every array is float32 ``(n, 8)``: position (3), normal (3),
texture coordinate (2), three rows per triangle, counter-clockwise seen from outside. Units: metres (the
unit primitives are scaled per shape by the renderer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "CYLINDER_STEPS",
    "PLANE_HALF_SIZE",
    "MeshPart",
    "box",
    "capsule",
    "cylinder",
    "outward",
    "plane",
    "read_mtl",
    "read_obj",
    "sphere_points",
]

CYLINDER_STEPS = 32
"""TinyRenderer's (and PyBullet's) tessellation of cylinders and capsules."""
PLANE_HALF_SIZE = 500.0
"""A ``GEOM_PLANE`` visual is drawn as a square this big, m."""


def outward(vertices: np.ndarray) -> np.ndarray:
    """Wind every triangle counter-clockwise seen from the side its normals point to (faces are culled
    by winding), and drop degenerate ones (the poles of a sphere)."""
    t = vertices.reshape(-1, 3, 8).copy()
    n = np.cross(t[:, 1, :3] - t[:, 0, :3], t[:, 2, :3] - t[:, 0, :3])
    keep = np.linalg.norm(n, axis=1) > 1e-12
    flip = np.einsum("ij,ij->i", n, t[:, :, 3:6].mean(axis=1)) < 0
    t[flip, 1], t[flip, 2] = t[flip, 2].copy(), t[flip, 1].copy()
    return t[keep].reshape(-1, 8)


def box() -> np.ndarray:
    """Unit cube [-0.5, 0.5]^3, 6 faces x 2 triangles, flat normals, each face's UVs spanning [0, 1]."""
    rows = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            # In-face axes (a, b) with a x b = n: triangles wind counter-clockwise seen from outside.
            a = np.zeros(3)
            a[(axis + 1) % 3] = 1.0
            b = np.cross(n, a)
            corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
            quad = [(0.5 * n + 0.5 * (s * a + t * b), ((s + 1) / 2, (t + 1) / 2)) for s, t in corners]
            for i in (0, 1, 2, 0, 2, 3):
                pos, uv = quad[i]
                rows.append([*pos, *n, *uv])
    return np.asarray(rows, np.float32)


def cylinder(radius: float, length: float, steps: int = CYLINDER_STEPS) -> np.ndarray:
    """Cylinder along z, centred, as TinyRenderer tessellates and shades it.

    PyBullet turns a cylinder into the convex hull of ``steps`` rim points on each cap (point k at angle
    2 pi k / steps from +y towards +x) and gives every hull vertex the normal ``normalize(position)``
    (bullet3 ``convertURDFToVisualShape``), so the caps of a flat disc are shaded with nearly horizontal
    normals. The "normal" column here holds the vertex POSITION: drawn with the normal matrix ``R S`` (not
    ``R S^-1``), it becomes ``R`` times the scaled position, which the fragment shader normalises. All the
    rim points of a cylinder have the same length, so this interpolates exactly as the unit normals do, for
    a unit mesh scaled to any radius and length. Caps are fanned from rim point 0.
    """
    ang = 2.0 * np.pi * np.arange(steps) / steps
    h = length / 2.0
    top = np.stack([radius * np.sin(ang), radius * np.cos(ang), np.full(steps, h)], axis=1)
    bottom = top * (1.0, 1.0, -1.0)

    def vertex(p: np.ndarray) -> list[float]:
        return [*p, *p, 0.5, 0.5]

    rows = []
    for k in range(steps):
        j = (k + 1) % steps
        rows += [vertex(bottom[k]), vertex(bottom[j]), vertex(top[j])]
        rows += [vertex(bottom[k]), vertex(top[j]), vertex(top[k])]
    for k in range(1, steps - 1):
        rows += [vertex(top[0]), vertex(top[k]), vertex(top[k + 1])]
        rows += [vertex(bottom[0]), vertex(bottom[k + 1]), vertex(bottom[k])]
    return np.asarray(rows, np.float32)


def sphere_points(radius: float, centre_z: float, rings: int, steps: int, upper: bool | None) -> np.ndarray:
    """(Hemi)sphere triangles, outward normals; ``upper``: None whole, True z >= 0 half, False z <= 0."""
    lo, hi = (0.0, np.pi) if upper is None else ((0.0, np.pi / 2) if upper else (np.pi / 2, np.pi))
    theta = np.linspace(lo, hi, rings + 1)
    phi = 2.0 * np.pi * np.arange(steps + 1) / steps

    def vert(t: float, f: float) -> list[float]:
        n = [math.sin(t) * math.sin(f), math.sin(t) * math.cos(f), math.cos(t)]
        return [radius * n[0], radius * n[1], centre_z + radius * n[2], *n, f / (2 * np.pi), t / np.pi]

    rows = []
    for i in range(rings):
        for k in range(steps):
            a, b = vert(theta[i], phi[k]), vert(theta[i], phi[k + 1])
            c, d = vert(theta[i + 1], phi[k]), vert(theta[i + 1], phi[k + 1])
            rows += [a, c, b, b, c, d]
    return np.asarray(rows, np.float32)


def capsule(radius: float, length: float) -> np.ndarray:
    side = cylinder(radius, length)[: 6 * CYLINDER_STEPS]  # the side only (the caps are in the hemispheres)
    # The capsule's side has true radial normals (its mesh is drawn unscaled).
    side[:, 3:6] = side[:, 0:3] * (1.0, 1.0, 0.0) / radius
    top = sphere_points(radius, length / 2, 8, CYLINDER_STEPS, True)
    bottom = sphere_points(radius, -length / 2, 8, CYLINDER_STEPS, False)
    return np.concatenate([side, top, bottom])


def plane() -> np.ndarray:
    s = PLANE_HALF_SIZE
    quad = [[-s, -s, 0, 0, 0, 1, 0, 0], [s, -s, 0, 0, 0, 1, 1, 0], [s, s, 0, 0, 0, 1, 1, 1]]
    quad += [[-s, -s, 0, 0, 0, 1, 0, 0], [s, s, 0, 0, 0, 1, 1, 1], [-s, s, 0, 0, 0, 1, 0, 1]]
    return np.asarray(quad, np.float32)


@dataclass
class MeshPart:
    """One material's triangles of an OBJ file, with its colour and texture (None: none)."""

    vertices: np.ndarray
    kd: tuple[float, float, float]
    texture: Path | None


def read_mtl(path: Path) -> dict[str, tuple[tuple[float, float, float], Path | None]]:
    materials: dict[str, tuple[tuple[float, float, float], Path | None]] = {}
    name = None
    for line in path.read_text().splitlines():
        words = line.split()
        if not words:
            continue
        if words[0] == "newmtl":
            name = " ".join(words[1:])
            materials[name] = ((1.0, 1.0, 1.0), None)
        elif name is not None and words[0] == "Kd" and len(words) >= 4:
            materials[name] = ((float(words[1]), float(words[2]), float(words[3])), materials[name][1])
        elif name is not None and words[0] == "map_Kd" and len(words) >= 2:
            materials[name] = (materials[name][0], path.parent / words[-1])
    return materials


def read_obj(path: str | Path) -> list[MeshPart]:
    """Triangles of a Wavefront OBJ, one part per material (faces fanned, missing normals made flat).

    Written here because the mesh libraries that read OBJ (trimesh, pywavefront) would be a dependency for
    a few dozen lines; this covers what PyBullet itself reads (``v``, ``vt``, ``vn``, ``f``, ``mtllib``,
    ``usemtl``, ``Kd``, ``map_Kd``).
    """
    path = Path(path)
    if path.suffix.lower() != ".obj":
        raise ValueError(f"gl renderer: only OBJ meshes are supported, not {path.name} (use renderer: tiny)")
    v: list[list[float]] = []
    vt: list[list[float]] = []
    vn: list[list[float]] = []
    materials: dict[str, tuple[tuple[float, float, float], Path | None]] = {}
    current = ""
    faces: dict[str, list[list[float]]] = {}
    for line in path.read_text().splitlines():
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        key = words[0]
        if key == "v":
            v.append([float(x) for x in words[1:4]])
        elif key == "vt":
            vt.append([float(x) for x in words[1:3]] + [0.0] * (2 - len(words[1:3])))
        elif key == "vn":
            vn.append([float(x) for x in words[1:4]])
        elif key == "mtllib":
            mtl = path.parent / " ".join(words[1:])
            if mtl.exists():
                materials.update(read_mtl(mtl))
        elif key == "usemtl":
            current = " ".join(words[1:])
        elif key == "f":
            idx = []
            for w in words[1:]:
                fields = (w.split("/") + ["", ""])[:3]
                iv = int(fields[0])
                it = int(fields[1]) if fields[1] else None
                inn = int(fields[2]) if fields[2] else None
                # OBJ indices are 1-based; negative ones count back from the end.
                idx.append(
                    (
                        iv - 1 if iv > 0 else len(v) + iv,
                        None if it is None else (it - 1 if it > 0 else len(vt) + it),
                        None if inn is None else (inn - 1 if inn > 0 else len(vn) + inn),
                    )
                )
            corners = []
            for iv, it, inn in idx:
                corners.append(
                    (v[iv], vt[it] if it is not None else [0.0, 0.0], vn[inn] if inn is not None else None)
                )
            cross = np.cross(
                np.subtract(corners[1][0], corners[0][0]), np.subtract(corners[2][0], corners[0][0])
            )
            norm = np.linalg.norm(cross)
            flat = (cross / norm).tolist() if norm > 0 else [0.0, 0.0, 1.0]
            tri = faces.setdefault(current, [])
            for k in range(1, len(corners) - 1):
                for pos, uv, n in (corners[0], corners[k], corners[k + 1]):
                    tri.append([*pos, *(n if n is not None else flat), *uv])
    parts = []
    for name, rows in faces.items():
        kd, tex = materials.get(name, ((1.0, 1.0, 1.0), None))
        parts.append(MeshPart(np.asarray(rows, np.float32), kd, tex))
    return parts
