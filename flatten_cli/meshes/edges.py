"""The edges of a cleaned triangle mesh as the later stages use them: half-edges, the boundary's
half-edges and its loops (rims), and the graph of edge lengths for shortest paths over the surface."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix

__all__ = ["boundary_half_edges", "edge_graph", "half_edges", "rims"]


def half_edges(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3t,) from, (3t,) to: half-edge 3 i + k runs from corner k of face i to corner k + 1."""
    return f.reshape(-1), np.roll(f, -1, axis=1).reshape(-1)


def boundary_half_edges(f: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The half-edges (from, to: all of them) and the indices of those whose edge only one face has."""
    a, b = half_edges(f)
    key = np.minimum(a, b) * (n + 1) + np.maximum(a, b)
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    return a, b, np.flatnonzero(counts[inverse] == 1)


def rims(f: np.ndarray, n: int) -> list[np.ndarray]:
    """Every closed boundary loop (3 vertices or more) as vertex ids in the order of the faces' winding."""
    from .slicing import chain_segments

    a, b, single = boundary_half_edges(f, n)
    return [nodes for nodes, closed in chain_segments(a[single], b[single], n) if closed and len(nodes) >= 3]


def edge_graph(v: np.ndarray, f: np.ndarray) -> csr_matrix:
    """(n, n) the edges' lengths, for shortest paths along edges (each edge once per face that has it;
    the graph is read as undirected)."""
    a, b = half_edges(f)
    w = np.linalg.norm(v[a] - v[b], axis=1) + 1e-300  # (a zero weight would be no edge)
    return coo_matrix((w, (a, b)), shape=(len(v),) * 2).tocsr()
