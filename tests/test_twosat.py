"""2-SAT solver against brute force (Aspvall–Plass–Tarjan; planner/twosat.py)."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.twosat import (
    clause_satisfied,
    implication_graph,
    solve_2sat,
    strongly_connected_components,
)


def brute_force(n, clauses):
    """All satisfying assignments of a 2-CNF by enumeration (2**n rows)."""
    grid = np.array(list(itertools.product([False, True], repeat=n)), dtype=bool).reshape(-1, n)
    c = np.asarray(clauses, dtype=np.int64).reshape(-1, 2)
    lits = grid[:, c >> 1] ^ (c & 1).astype(bool)  # (2**n, m, 2)
    return grid[lits.any(axis=2).all(axis=1)]


@st.composite
def formulas(draw):
    n = draw(st.integers(1, 12))
    m = draw(st.integers(0, 4 * n))
    lits = st.integers(0, 2 * n - 1)
    clauses = draw(st.lists(st.tuples(lits, lits), min_size=m, max_size=m))
    return n, clauses


@settings(max_examples=400, deadline=None)
@given(formulas())
def test_matches_brute_force(formula):
    n, clauses = formula
    solution = solve_2sat(n, clauses)
    models = brute_force(n, clauses)
    assert solution.satisfiable == (len(models) > 0)
    if solution.satisfiable:
        assert clause_satisfied(clauses, solution.assignment).all()
    else:
        check_cycle(n, clauses, solution)


def check_cycle(n, clauses, solution):
    """The evidence is a real implication cycle x → … → ¬x → … → x built from the clauses."""
    x = solution.conflict_variable
    steps = solution.cycle
    assert steps[0].source == 2 * x and steps[-1].target == 2 * x
    assert 2 * x + 1 in [s.target for s in steps]
    for a, b in zip(steps, steps[1:]):
        assert a.target == b.source
    for s in steps:
        p, q = clauses[s.clause]
        # clause p ∨ q yields ¬p → q and ¬q → p
        assert (s.source, s.target) in {(p ^ 1, q), (q ^ 1, p)}


def test_classic_unsatisfiable():
    # (x ∨ y)(x ∨ ¬y)(¬x ∨ y)(¬x ∨ ¬y)
    clauses = [(0, 2), (0, 3), (1, 2), (1, 3)]
    solution = solve_2sat(2, clauses)
    assert not solution.satisfiable
    check_cycle(2, clauses, solution)


def test_unit_clauses_and_empty_formula():
    assert solve_2sat(3, []).satisfiable
    s = solve_2sat(2, [(1, 1), (0, 2)])  # ¬x0, x0 ∨ x1
    assert s.satisfiable and not s.assignment[0] and s.assignment[1]
    assert not solve_2sat(1, [(0, 0), (1, 1)]).satisfiable


def test_tarjan_numbering_is_reverse_topological():
    # chain 0 -> 1 -> 2, and a 2-cycle 3 <-> 4 reaching 0
    indptr = np.array([0, 1, 2, 2, 4, 5])
    targets = np.array([1, 2, 4, 0, 3])
    comp = strongly_connected_components(indptr, targets)
    assert comp[3] == comp[4]
    assert comp[2] < comp[1] < comp[0] < comp[3]


def test_long_chain_needs_no_recursion():
    # x0 → x1 → … → x_{n-1} → ¬x0: forces x0 false; far beyond the recursion limit
    n = 200_000
    v = np.arange(n - 1)
    clauses = np.stack([2 * v + 1, 2 * (v + 1)], axis=1)  # ¬x_v ∨ x_{v+1}
    clauses = np.vstack([clauses, [[2 * (n - 1) + 1, 1]]])  # ¬x_{n-1} ∨ ¬x0
    solution = solve_2sat(n, clauses)
    assert solution.satisfiable and not solution.assignment[0]
    assert clause_satisfied(clauses, solution.assignment).all()


def test_graph_arcs():
    indptr, targets, clause = implication_graph(2, [(0, 3)])  # x0 ∨ ¬x1: ¬x0 → ¬x1, x1 → x0
    arcs = {(v, int(targets[k]), int(clause[k])) for v in range(4) for k in range(indptr[v], indptr[v + 1])}
    assert arcs == {(1, 3, 0), (2, 0, 0)}


def test_literal_out_of_range():
    with pytest.raises(ValueError):
        solve_2sat(1, [(0, 2)])
