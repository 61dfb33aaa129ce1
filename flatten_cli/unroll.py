"""Exact unrolling of a triangle strip (a boundary triangulation between two directrices).

Every triangle keeps its three 3D edge lengths. Instead of placing vertex after vertex, the flat
direction of every ruling follows from a running sum of the triangles' corner angles, and every
boundary edge from that direction and its own corner angle, so the whole strip is two cumulative
sums.
"""

from __future__ import annotations

import numpy as np

__all__ = ["strip_triangles", "unroll_strip"]


def _angle(at: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Corner angle at `at` between the rays to p and q; (n, 3) each -> (n,)."""
    a, b = p - at, q - at
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))


def strip_triangles(path: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of the strip in local vertex numbering (A_i -> i, B_j -> m + j).

    path : (k, 2) int ; returns triangles (k-1, 3) int, counter-clockwise when A runs along the
    bottom from left to right, and a_step (k-1,) bool (True where the step advances A).
    """
    i, j = path[:, 0], path[:, 1]
    a_step = np.diff(i) == 1
    third = np.where(a_step, i[1:], m + j[1:])
    tri = np.column_stack([i[:-1], third, m + j[:-1]])
    # (A_i, A_i+1, B_j) and (A_i, B_j+1, B_j) are both counter-clockwise with A below B.
    return tri, a_step


def unroll_strip(a_pts: np.ndarray, b_pts: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Flat positions of the strip's vertices, A first then B.

    a_pts : (m, 3) float, b_pts : (n, 3) float  the two directrices
    path  : (k, 2) int  the rulings, first and last of non-zero length
    returns (m + n, 2) float ; A_0 at the origin, the first ruling along +y.
    """
    i, j = path[:, 0], path[:, 1]
    a_step = np.diff(i) == 1
    A0, B0 = a_pts[i[:-1]], b_pts[j[:-1]]
    A1, B1 = a_pts[i[1:]], b_pts[j[1:]]
    # The ruling turns counter-clockwise by the angle at B when A advances, clockwise by the
    # angle at A when B advances.
    turn = np.where(a_step, _angle(B0, A0, A1), -_angle(A0, B0, B1))
    phi = np.pi / 2 + np.concatenate([[0.0], np.cumsum(turn)])
    # Edge A_i -> A_i+1 leaves the ruling direction clockwise by the corner angle at A_i;
    # edge B_j -> B_j+1 leaves the reversed ruling counter-clockwise by the corner angle at B_j.
    a_dir = phi[:-1] - _angle(A0, B0, A1)
    b_dir = phi[:-1] + np.pi + _angle(B0, A0, B1)
    a_len = np.linalg.norm(A1 - A0, axis=1)
    b_len = np.linalg.norm(B1 - B0, axis=1)
    a_vec = (a_len * a_step)[:, None] * np.column_stack([np.cos(a_dir), np.sin(a_dir)])
    b_vec = (b_len * ~a_step)[:, None] * np.column_stack([np.cos(b_dir), np.sin(b_dir)])
    m, n = len(a_pts), len(b_pts)
    flat = np.full((m + n, 2), np.nan)
    a_pos = np.vstack([[0.0, 0.0], np.cumsum(a_vec, axis=0)])
    first_len = np.linalg.norm(b_pts[j[0]] - a_pts[i[0]])
    b_pos = np.vstack([[0.0, first_len], [0.0, first_len] + np.cumsum(b_vec, axis=0)])
    # Positions are recorded when a vertex is first reached along the path.
    a_first = np.concatenate([[True], a_step])
    b_first = np.concatenate([[True], ~a_step])
    flat[i[a_first]] = a_pos[a_first]
    flat[m + j[b_first]] = b_pos[b_first]
    return flat
