"""The maze-folding file of Rabbit Ear (tests/data/external/rabbit-ear): our folded state against its own."""

import json
from pathlib import Path

import numpy as np

from planner.formats import load_design
from planner.folded_state import folded_state

MAZE = Path(__file__).resolve().parent / "data" / "external" / "rabbit-ear" / "maze-8x8.fold"


def _rigid_fit(P: np.ndarray, Q: np.ndarray):
    """Best rotation (det ±1) and translation taking points P onto Q (Kabsch); the residual."""
    p0, q0 = P.mean(axis=0), Q.mean(axis=0)
    U, _, Vt = np.linalg.svd((P - p0).T @ (Q - q0))
    R = U @ Vt
    return R, np.abs((P - p0) @ R + q0 - Q).max()


def test_the_maze_folds_to_rabbit_ears_folded_form():
    """Rabbit Ear's maze-8x8.fold carries its own folded state (the top frame, ``foldedForm``)
    beside the crease pattern (``file_frames[0]``): ours, computed from the crease pattern alone on
    its 108 × 108 grid, is the same point set up to a rigid motion (an independent folder's oracle)."""
    f = json.loads(MAZE.read_text(encoding="utf-8"))
    cp = np.array(f["file_frames"][0]["vertices_coords"], float)
    folded = np.array(f["vertices_coords"], float)
    d = load_design(str(MAZE))
    assert (d.sheet.nx, d.sheet.ny) == (108, 108)
    scale = d.sheet.nx / (cp.max(axis=0) - cp.min(axis=0))[0]  # lattice units per file unit
    lattice = np.rint((cp - cp.min(axis=0)) * scale).astype(np.int64)
    st = folded_state(d)
    assert st.max_closure <= 1e-9
    ours = st.vertices_coords[d.sheet.vertex_index(lattice[:, 0], lattice[:, 1])] / scale
    R, residual = _rigid_fit(ours, folded)
    assert residual < 1e-9
    assert np.linalg.det(R) > 0  # a rotation, not a mirror: mountains and valleys agree
