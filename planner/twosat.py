"""Linear-time 2-SAT (Aspvall, Plass & Tarjan 1979), used by the threading planner (paper §5;
docs/design.md §3.6).

Literals are integers: variable ``v`` is literal ``2 v`` and its negation ``2 v + 1``, so
``lit ^ 1`` negates. A clause ``(a, b)`` means ``a ∨ b`` and gives the implications ``¬a → b`` and
``¬b → a``. The formula is satisfiable iff no variable shares a strongly connected component of
the implication graph with its negation; Tarjan's algorithm numbers the components in reverse
topological order (sinks first), and then ``x`` is true iff ``comp[x] < comp[¬x]``.

The SCC search is iterative (an explicit call stack), so deep implication chains — a 128 × 128
sheet has ~10⁵ literals — never hit Python's recursion limit. When the formula is unsatisfiable
the evidence is an implication cycle ``x → … → ¬x → … → x``, each step naming the clause it uses.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


def negate(lit):
    """The complementary literal (vectorised)."""
    return np.bitwise_xor(lit, 1)


@dataclass(frozen=True)
class Implication:
    """One step ``source → target`` of an implication cycle, forced by clause ``clause``."""

    source: int
    target: int
    clause: int


@dataclass(frozen=True)
class TwoSatSolution:
    """Result of :func:`solve_2sat`.

    ``assignment`` (n,) bool is set when satisfiable. Otherwise ``conflict_variable`` is a variable
    whose literals lie on one cycle, and ``cycle`` is that cycle: implications from the positive
    literal to its negation and back (consecutive steps chain, the last ends where the first starts).
    ``components`` (2n,) are Tarjan's component numbers of the literals.
    """

    satisfiable: bool
    assignment: np.ndarray | None
    components: np.ndarray
    conflict_variable: int | None = None
    cycle: tuple[Implication, ...] = ()


def implication_graph(num_vars: int, clauses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR implication graph of a 2-CNF: ``(indptr, targets, edges_clause)``.

    Clause ``c = (a, b)`` contributes the arcs ``¬a → b`` and ``¬b → a``; ``edges_clause`` names
    the clause of every arc. O(n + m) memory and time (one stable counting sort by source).
    """
    clauses = np.asarray(clauses, dtype=np.int64).reshape(-1, 2)
    n = 2 * num_vars
    if len(clauses) and (clauses.min() < 0 or clauses.max() >= n):
        raise ValueError(f"literal out of range for {num_vars} variables")
    a, b = clauses[:, 0], clauses[:, 1]
    sources = np.concatenate([a ^ 1, b ^ 1])
    targets = np.concatenate([b, a])
    clause_of = np.concatenate([np.arange(len(clauses))] * 2)
    order = np.argsort(sources, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(sources, minlength=n), out=indptr[1:])
    return indptr, targets[order], clause_of[order]


def strongly_connected_components(indptr: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Tarjan's strongly connected components, iteratively, numbered in order of completion.

    Tarjan (1972): a component is complete when its root's lowlink equals its index, and
    completion order is a reverse topological order of the condensation (a component is numbered
    before every component that reaches it). The recursion is replaced by an explicit stack of
    vertices with a per-vertex arc cursor. O(V + E).
    """
    n = len(indptr) - 1
    ptr = indptr.tolist()
    adj = targets.tolist()
    index = [-1] * n
    low = [0] * n
    comp = [-1] * n
    cursor = ptr[:-1]  # next arc to scan, per vertex
    stack: list[int] = []  # Tarjan's stack of vertices not yet in a component
    counter = 0
    ncomp = 0
    for root in range(n):
        if index[root] >= 0:
            continue
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        calls = [root]
        while calls:
            v = calls[-1]
            i, end = cursor[v], ptr[v + 1]
            descended = False
            while i < end:
                w = adj[i]
                i += 1
                if index[w] < 0:
                    cursor[v] = i
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    calls.append(w)
                    descended = True
                    break
                if comp[w] < 0 and index[w] < low[v]:  # w is on the stack
                    low[v] = index[w]
            if descended:
                continue
            cursor[v] = end
            calls.pop()
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    comp[w] = ncomp
                    if w == v:
                        break
                ncomp += 1
            if calls:
                u = calls[-1]
                if low[v] < low[u]:
                    low[u] = low[v]
    return np.asarray(comp, dtype=np.int64)


def solve_2sat(num_vars: int, clauses) -> TwoSatSolution:
    """Decide a 2-CNF formula and return a satisfying assignment or an implication cycle.

    Aspvall, Plass & Tarjan (1979), "A linear-time algorithm for testing the truth of certain
    quantified boolean formulas": satisfiable iff no ``x`` and ``¬x`` share a strongly connected
    component; then ``x = comp[x] < comp[¬x]`` with Tarjan's numbering satisfies every clause.
    ``clauses`` is (m, 2) literals (``2v`` = x_v, ``2v+1`` = ¬x_v); a unit clause is ``(a, a)``.
    O(n + m) time.
    """
    clauses = np.asarray(clauses, dtype=np.int64).reshape(-1, 2)
    indptr, targets, edges_clause = implication_graph(num_vars, clauses)
    comp = strongly_connected_components(indptr, targets)
    pos, neg = comp[0::2], comp[1::2]
    bad = np.flatnonzero(pos == neg)
    if len(bad) == 0:
        return TwoSatSolution(True, pos < neg, comp)
    x = int(bad[0])
    there = _shortest_path(indptr, targets, edges_clause, comp, 2 * x, 2 * x + 1)
    back = _shortest_path(indptr, targets, edges_clause, comp, 2 * x + 1, 2 * x)
    return TwoSatSolution(False, None, comp, x, tuple(there + back))


def _shortest_path(indptr, targets, edges_clause, comp, start: int, goal: int) -> list[Implication]:
    """Breadth-first implication path inside the component of ``start`` (it contains ``goal``)."""
    c = comp[start]
    parent = {start: None}
    queue = deque([start])
    while queue:
        v = queue.popleft()
        if v == goal:
            break
        for k in range(indptr[v], indptr[v + 1]):
            w = int(targets[k])
            if w not in parent and comp[w] == c:
                parent[w] = (v, int(edges_clause[k]))
                queue.append(w)
    path = []
    v = goal
    while parent[v] is not None:
        u, clause = parent[v]
        path.append(Implication(u, v, clause))
        v = u
    return path[::-1]


def clause_satisfied(clauses, assignment) -> np.ndarray:
    """(m,) whether each clause holds under a (n,) bool assignment (vectorised)."""
    clauses = np.asarray(clauses, dtype=np.int64).reshape(-1, 2)
    value = np.asarray(assignment, dtype=bool)[clauses >> 1] ^ (clauses & 1).astype(bool)
    return value.any(axis=1)
