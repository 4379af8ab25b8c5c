"""The folded shape as a triangle mesh: STL and GLB (docs/design.md §4).

One triangle per tile, with the tile's own three corners (vertices are not welded), so flat
shading shows every fold and an invalid state still shows what each tile's placement is. GLB
gets a double-sided material, since a folded sheet is seen from both sides. No Draco, no texture.
"""

from __future__ import annotations

import numpy as np
import trimesh

#: Paper-white sheet colour of GLB exports (RGBA 0..1).
SHEET_COLOUR = (0.93, 0.91, 0.86, 1.0)


def folded_mesh(state) -> trimesh.Trimesh:
    """A :class:`trimesh.Trimesh` of a :class:`~planner.folded_state.FoldedState`, tile f = face f."""
    coords = np.asarray(state.faces_coords, dtype=float)  # (F, 3, 3)
    F = len(coords)
    mesh = trimesh.Trimesh(
        vertices=coords.reshape(-1, 3),
        faces=np.arange(3 * F, dtype=np.int64).reshape(F, 3),
        process=False,
        validate=False,
    )
    mesh.metadata["name"] = state.design.name
    return mesh


def stl_bytes(state) -> bytes:
    """Binary STL of the folded state."""
    return folded_mesh(state).export(file_type="stl")


def glb_bytes(state) -> bytes:
    """Binary glTF of the folded state, one double-sided mesh."""
    mesh = folded_mesh(state)
    material = trimesh.visual.material.PBRMaterial(
        name="sheet", baseColorFactor=SHEET_COLOUR, metallicFactor=0.0, roughnessFactor=0.9, doubleSided=True
    )
    mesh.visual = trimesh.visual.TextureVisuals(material=material)
    scene = trimesh.Scene()
    scene.add_geometry(mesh, geom_name=state.design.name or "sheet")
    return scene.export(file_type="glb")
