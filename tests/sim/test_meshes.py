"""The meshes the gl renderer draws (``marl_land.sim.meshes``): the OBJ reader and the primitives' winding."""

from __future__ import annotations

import numpy as np
import pytest

from marl_land.sim import meshes


def test_obj_reader_fans_polygons_uses_negative_indices_and_materials(tmp_path) -> None:
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 1 0 0\nnewmtl tex\nKd 1 1 1\nmap_Kd t.png\n")
    (tmp_path / "m.obj").write_text(
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 1\n"
        "usemtl red\nf 1 2 3 4\nusemtl tex\nf -4/-2 -3/-1 -2/-1\n"
    )
    parts = {part.kd: part for part in meshes.read_obj(tmp_path / "m.obj")}
    red = parts[(1.0, 0.0, 0.0)]
    assert red.vertices.shape == (6, 8) and red.texture is None
    np.testing.assert_allclose(red.vertices[:, 3:6], [[0, 0, 1]] * 6)  # flat normals made up
    textured = parts[(1.0, 1.0, 1.0)]
    assert textured.texture == tmp_path / "t.png" and textured.vertices.shape == (3, 8)
    np.testing.assert_allclose(textured.vertices[:, :3], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])


def test_obj_reader_refuses_other_formats(tmp_path) -> None:
    with pytest.raises(ValueError, match=r"only OBJ meshes.*mesh\.stl"):
        meshes.read_obj(tmp_path / "mesh.stl")


@pytest.mark.parametrize("maker", [meshes.box, lambda: meshes.outward(meshes.cylinder(0.1, 0.3))])
def test_primitive_triangles_wind_outwards(maker) -> None:
    t = maker().reshape(-1, 3, 8)
    n = np.cross(t[:, 1, :3] - t[:, 0, :3], t[:, 2, :3] - t[:, 0, :3])
    assert (np.einsum("ij,ij->i", n, t[:, :, 3:6].mean(axis=1)) > 0).all()
