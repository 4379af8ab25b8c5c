"""Folded-state meshes: STL and GLB."""

from __future__ import annotations

import io
import struct

import numpy as np
import trimesh

from planner.design import Crease, Design
from planner.folded_state import folded_state
from planner.formats.mesh import folded_mesh, glb_bytes, stl_bytes

def _r90(p):  # quarter turn of the 4 × 4 sheet about its centre
    return (4 - p[1], p[0])


def _tray() -> Design:
    """docs/design.md §2's checked reference: the 4 × 4 tray, corner flaps tucked inside."""
    creases = [Crease((1, 1), (3, 1), 90), Crease((3, 1), (3, 3), 90), Crease((3, 3), (1, 3), 90), Crease((1, 3), (1, 1), 90)]
    corner = [((1, 0), (1, 1), 90), ((0, 0), (1, 1), -180), ((0, 1), (1, 1), 180)]  # wall side, diagonal, other
    for _ in range(4):
        creases += [Crease(p, q, a) for p, q, a in corner]
        corner = [(_r90(p), _r90(q), a) for p, q, a in corner]
    return Design.from_creases("tray", 4, 4, creases)


TRAY = _tray()


def test_tray_reference_is_valid():
    state = folded_state(TRAY)
    assert state.max_closure < 1e-12


def test_mesh_is_one_triangle_per_tile_with_the_tiles_corners():
    state = folded_state(TRAY)
    mesh = folded_mesh(state)
    assert len(mesh.faces) == TRAY.sheet.num_faces
    assert np.array_equal(mesh.triangles, state.faces_coords)
    # Tiles are rigid: the folded area is the sheet's.
    assert abs(mesh.area - 16.0) < 1e-12


def test_stl_bytes_is_binary_stl_of_the_tiles():
    state = folded_state(TRAY)
    data = stl_bytes(state)
    (count,) = struct.unpack("<I", data[80:84])
    assert count == TRAY.sheet.num_faces and len(data) == 84 + 50 * count
    back = trimesh.load(io.BytesIO(data), file_type="stl")
    assert np.allclose(back.bounds, folded_mesh(state).bounds, atol=1e-6)


def test_glb_bytes_loads_back_double_sided():
    state = folded_state(TRAY)
    data = glb_bytes(state)
    assert data[:4] == b"glTF"
    scene = trimesh.load(io.BytesIO(data), file_type="glb")
    (geometry,) = scene.geometry.values()
    assert len(geometry.faces) == TRAY.sheet.num_faces
    assert geometry.visual.material.doubleSided
    assert np.allclose(scene.bounds, folded_mesh(state).bounds, atol=1e-6)
