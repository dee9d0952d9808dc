"""Water pockets without a free surface: rows of the PPE that no Dirichlet row reaches.

A pocket of water touching only walls (a few particles trapped in a corner, spray caught
between walls) has a pure-Neumann block in the PPE: singular, and CG diverges on it. The
assembly (ppe.assemble) finds such pockets here and treats them as free surface.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True)
def _anchored_rows(indptr, cols, vals, anchored):
    for i in prange(len(indptr) - 1):
        diag = 0.0
        off = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            if cols[k] == i:
                diag = vals[k]
            else:
                off += abs(vals[k])
        # a row coupled to a Dirichlet neighbour only at round-off level does not anchor
        anchored[i] = diag - off > 1e-6 * abs(diag)


SWEEPS_BEFORE_SEARCH = 4


@njit(cache=True)
def _reach(indptr, cols, anchored, reached):
    """Rows connected to an anchored row in the matrix graph.

    First sweeps in index order, alternately backward and forward, each marking the rows with a
    marked neighbour: in water numbered along its longer extent with the free surface at the
    high end of each column (geometry.fluid_points) the first backward sweep carries the mark
    from the surface down every column, and a second finds nothing new. Sweeps stream through
    the matrix in order; a breadth-first search reads it in a random order, which is slow on a
    large matrix. Where marks still spread after a few sweeps (water a sweep does
    not cross in order, e.g. after a dam break has mixed the numbering), a breadth-first
    search from the marked rows finishes. Either way the result is the connected set."""
    n = len(indptr) - 1
    for i in range(n):
        reached[i] = anchored[i]
    for sweep in range(SWEEPS_BEFORE_SEARCH):
        changed = False
        for t in range(n):
            i = n - 1 - t if sweep % 2 == 0 else t
            if reached[i]:
                continue
            for k in range(indptr[i], indptr[i + 1]):
                if reached[cols[k]]:
                    reached[i] = True
                    changed = True
                    break
        if not changed:
            return
    queue = np.empty(n, dtype=np.int64)
    tail = 0
    for i in range(n):
        if reached[i]:
            queue[tail] = i
            tail += 1
    head = 0
    while head < tail:
        i = queue[head]
        head += 1
        for k in range(indptr[i], indptr[i + 1]):
            j = cols[k]
            if not reached[j]:
                reached[j] = True
                queue[tail] = j
                tail += 1


def unanchored_rows(A, anchored=None) -> np.ndarray:
    """Rows in connected blocks of A (structurally symmetric) with no Dirichlet row and no row
    coupled to one: one O(nnz) pass in Numba (scipy's connected components plus the row sums
    cost a large share of the assembly's time; docs/performance.md)."""
    n = A.shape[0]
    if anchored is None:  # else the assembly's (_fill_rows), the same test on the same rows
        anchored = np.empty(n, dtype=np.bool_)
        _anchored_rows(A.indptr, A.indices, A.data, anchored)
    reached = np.zeros(n, dtype=np.bool_)
    _reach(A.indptr, A.indices, anchored, reached)
    return np.nonzero(~reached)[0]
