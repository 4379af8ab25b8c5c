import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from planner.errors import DesignError
from planner.sheet import ORIENTATIONS, Sheet, compose_orientations, inverse_orientation


def test_counts_8x8_match_the_paper():
    s = Sheet(8, 8)
    assert s.num_vertices == 81
    assert s.num_faces == 128
    assert len(s.hinges) == 176
    assert s.num_edges - len(s.hinges) == 32


def test_counts_4x4():
    s = Sheet(4, 4)
    assert len(s.hinges) == 40 and s.num_faces == 32


@given(st.integers(1, 12), st.integers(1, 12))
@settings(max_examples=40, deadline=None)
def test_counts_and_topology_any_sheet(nx, ny):
    s = Sheet(nx, ny)
    E = nx * (ny + 1) + ny * (nx + 1) + nx * ny
    assert s.num_edges == E
    assert len(s.hinges) == E - 2 * (nx + ny)
    c = s.vertices_coords[s.faces_vertices].astype(float)
    u, w = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]
    area2 = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    assert np.all(area2 == 1.0)  # counter-clockwise, half a unit square
    # every tile edge joins its own corners k and k+1
    ev = s.edges_vertices[s.faces_edges]
    fv = s.faces_vertices
    assert np.array_equal(np.sort(ev, axis=2), np.sort(np.stack([fv, np.roll(fv, -1, 1)], 2), axis=2))
    # the left face of u→v traverses u→v
    for e in range(s.num_edges):
        left, right = s.edges_faces[e]
        u, v = s.edges_vertices[e]
        if left >= 0:
            f = list(s.faces_vertices[left])
            assert f[(f.index(u) + 1) % 3] == v
        if right >= 0:
            f = list(s.faces_vertices[right])
            assert f[(f.index(v) + 1) % 3] == u
    # Euler characteristic of a disc
    assert s.num_vertices - s.num_edges + s.num_faces == 1


def test_diagonals_alternate_and_corners_point_at_centre():
    s = Sheet(4, 4)
    for p, q in [((0, 0), (1, 1)), ((4, 0), (3, 1)), ((4, 4), (3, 3)), ((0, 4), (1, 3))]:
        assert s.edge_at(p, q) >= 0
    assert s.edge_at((1, 0), (0, 1)) == -1


def test_vertex_degrees_and_sectors():
    s = Sheet(6, 4)
    edges, _, sectors = s.interior_star
    for row, v in enumerate(s.interior_vertices):
        i, j = s.vertices_coords[v]
        deg = int((edges[row] >= 0).sum())
        assert deg == (8 if (i + j) % 2 == 0 else 4)
        assert np.allclose(sectors[row, :deg], 2 * np.pi / deg)


def _segments(s):
    c = s.vertices_coords
    return {frozenset(map(tuple, c[e])) for e in s.edges_vertices}


MAPS = {
    "id": lambda i, j, nx, ny: (i, j),
    "r90": lambda i, j, nx, ny: (ny - j, i),
    "r180": lambda i, j, nx, ny: (nx - i, ny - j),
    "r270": lambda i, j, nx, ny: (j, nx - i),
    "mx": lambda i, j, nx, ny: (nx - i, j),
    "my": lambda i, j, nx, ny: (i, ny - j),
    "md": lambda i, j, nx, ny: (j, i),
    "ma": lambda i, j, nx, ny: (ny - j, nx - i),
}


@pytest.mark.parametrize("nx,ny", [(4, 4), (8, 8), (3, 3), (5, 5), (4, 6), (3, 4), (5, 2), (1, 1)])
def test_d4_allowed_exactly_when_it_maps_the_hinge_pattern_onto_itself(nx, ny):
    s = Sheet(nx, ny)
    segs = _segments(s)
    for name in ORIENTATIONS:
        f = MAPS[name]
        image = {frozenset(f(i, j, nx, ny) for i, j in seg) for seg in segs}
        if image == segs:
            o = s.orientation(name)
            assert sorted(o.edges) == list(range(s.num_edges))
            assert sorted(o.faces) == list(range(s.num_faces))
            assert np.array_equal(np.sort(o.edges[s.hinges]), s.hinges)
            c = s.vertices_coords
            for e in range(s.num_edges):
                img = frozenset(f(int(i), int(j), nx, ny) for i, j in c[s.edges_vertices[e]])
                assert img == frozenset(map(tuple, c[s.edges_vertices[o.edges[e]]]))
        else:
            with pytest.raises(DesignError):
                s.orientation(name)
            assert name not in s.allowed_orientations


def test_even_square_sheet_allows_all_eight():
    assert Sheet(8, 8).allowed_orientations == ORIENTATIONS
    assert set(Sheet(4, 6).allowed_orientations) == {"id", "r180", "mx", "my"}


def test_orientation_permutations_compose_like_d4():
    s = Sheet(4, 4)
    for a in ORIENTATIONS:
        for b in ORIENTATIONS:
            pa, pb = s.orientation(a).edges, s.orientation(b).edges
            assert np.array_equal(pa[pb], s.orientation(compose_orientations(a, b)).edges)
        assert compose_orientations(a, inverse_orientation(a)) == "id"


@pytest.mark.parametrize("s_factor", [1, 2, 3, 5])
def test_refinement_is_exact(s_factor):
    s = Sheet(3, 2)
    fine = s.refine(s_factor)
    idx = s.refinement_edges(s_factor)
    assert len(np.unique(idx)) == idx.size  # no fine edge used twice
    c, fc = s.vertices_coords, fine.vertices_coords
    for e in range(s.num_edges):
        a, b = c[s.edges_vertices[e]] * s_factor
        pts = {tuple(p) for fe in idx[e] for p in fc[fine.edges_vertices[fe]]}
        expected = {tuple(a + (b - a) * k // s_factor) for k in range(s_factor + 1)}
        assert pts == expected
        # hinges stay hinges, boundary stays boundary
        assert np.all(fine.edges_is_hinge[idx[e]] == s.edges_is_hinge[e])


def test_bad_sheets_are_refused():
    for bad in [(0, 3), (3, -1), (1000, 4)]:
        with pytest.raises(DesignError):
            Sheet(*bad)
    with pytest.raises(DesignError):
        Sheet(2.5, 2)
    with pytest.raises(DesignError, match="unknown orientation"):
        Sheet(2, 2).orientation("r45")
