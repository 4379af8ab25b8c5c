"""Unfolding a folded form back to its crease pattern (docs/design.md §4)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.design import Crease, Design
from planner.errors import FormatError
from planner.folded_state import folded_state
from planner.formats.unfold import align_boundary, geometric_fold_angles, unfold_folded_form


def _design() -> Design:
    return Design.from_creases("pleat", 4, 3, [Crease((1, 0), (1, 3), 120), Crease((2, 0), (2, 3), -60)])


def test_a_folded_state_unfolds_to_its_sheet_up_to_a_rigid_motion():
    d = _design()
    s = d.sheet
    state = folded_state(d)
    faces = s.faces_vertices.tolist()
    flat = unfold_folded_form(state.vertices_coords, faces, "t")
    flat = align_boundary(flat, faces)
    # an isometry of the plane: every distance of the lattice is kept
    c = s.vertices_coords.astype(float)
    assert np.allclose(np.linalg.norm(flat[:, None] - flat[None], axis=-1), np.linalg.norm(c[:, None] - c[None], axis=-1), atol=1e-9)
    # the boundary is axis-aligned again
    span = np.ptp(flat, axis=0)
    assert np.allclose(sorted(span), [3, 4], atol=1e-9)


def test_angles_measured_from_the_faces():
    d = _design()
    s = d.sheet
    state = folded_state(d)
    rho = geometric_fold_angles(state.vertices_coords, s.faces_vertices.tolist(), s.edges_vertices, None)
    assert np.allclose(rho, d.fold_angles, atol=1e-9)


def test_a_cone_does_not_unfold():
    ring = [[np.cos(t), np.sin(t), 0.0] for t in np.linspace(0, 2 * np.pi, 6)[:-1]]
    coords = np.array([[0.0, 0.0, 1.0]] + ring)
    faces = [[0, 1 + k, 1 + (k + 1) % 5] for k in range(5)]
    with pytest.raises(FormatError, match="does not unfold to a flat sheet"):
        unfold_folded_form(coords, faces, "cone")
