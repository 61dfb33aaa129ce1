"""A triangle mesh cut along level lines of a field at its vertices, so that pieces made of the
triangles between two levels have those level lines, not zig-zags of triangle edges, as outlines.

A vertex within SNAP of a level (as a share of the field's mean step along its edges) is taken to
lie on it: the line then runs through that vertex instead of close beside it, so no small or
thin triangle is made (ARAP weighs triangles by area, and strains small ones the most)."""

from __future__ import annotations

import numpy as np

__all__ = ["cut_along_levels"]

SNAP = 0.2


def _points_on(vertices: np.ndarray, field: np.ndarray, p: np.ndarray, q: np.ndarray, level: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One new point per edge (p, q) crossing the level (shared by the triangles on both sides):
    their positions, and for each given edge the index of its point among them."""
    key = np.sort(np.stack([p, q], 1), axis=1)
    unique, inverse = np.unique(key, axis=0, return_inverse=True)
    a, b = unique[:, 0], unique[:, 1]
    t = np.clip((level - field[a]) / (field[b] - field[a]), 0.0, 1.0)
    return vertices[a] + t[:, None] * (vertices[b] - vertices[a]), inverse.reshape(-1), unique


def _rotated(tri: np.ndarray, first: np.ndarray) -> np.ndarray:
    order = (first[:, None] + np.arange(3)[None, :]) % 3
    return tri[np.arange(len(tri))[:, None], order]


def _local_step(faces: np.ndarray, field: np.ndarray) -> np.ndarray:
    """(n,) the mean change of the field along each vertex's edges."""
    a, b = faces.reshape(-1), np.roll(faces, -1, axis=1).reshape(-1)
    step = np.abs(field[a] - field[b])
    total = np.bincount(a, step, len(field)) + np.bincount(b, step, len(field))
    count = np.bincount(a, minlength=len(field)) + np.bincount(b, minlength=len(field))
    return total / np.maximum(count, 1)


def _cut_once(vertices: np.ndarray, faces: np.ndarray, field: np.ndarray, parent: np.ndarray,
              level: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    field = np.where(np.abs(field - level) <= SNAP * _local_step(faces, field), level, field)
    value = field[faces]
    above, below = value > level, value < level
    on = ~above & ~below
    crossing = above.any(axis=1) & below.any(axis=1)
    if not crossing.any():
        return vertices, faces, field, parent
    through = crossing & on.any(axis=1)  # the line runs through one corner: two triangles
    split = crossing & ~through  # one corner alone on its side: three
    t1 = _rotated(faces[through], np.argmax(on[through], axis=1))  # the corner on the line first
    up = above[split]
    lone = np.where(up.sum(axis=1) == 1, np.argmax(up, axis=1), np.argmax(below[split], axis=1))
    t2 = _rotated(faces[split], lone)  # the lone corner first, the turning order kept
    a, b, c = t2[:, 0], t2[:, 1], t2[:, 2]
    # one new point per crossed edge, shared by the triangles on both of its sides
    points, index, _ = _points_on(vertices, field, np.concatenate([t1[:, 1], a, a]),
                                  np.concatenate([t1[:, 2], b, c]), level)
    index = index + len(vertices)
    m, ab, ac = np.split(index, [len(t1), len(t1) + len(t2)])
    new_faces = [np.stack([t1[:, 0], t1[:, 1], m], 1), np.stack([t1[:, 0], m, t1[:, 2]], 1),
                 np.stack([a, ab, ac], 1), np.stack([ab, b, c], 1), np.stack([ab, c, ac], 1)]
    new_parent = [parent[through]] * 2 + [parent[split]] * 3
    faces = np.vstack([faces[~crossing], *new_faces])
    parent = np.concatenate([parent[~crossing], *new_parent])
    return (np.vstack([vertices, points]), faces, np.concatenate([field, np.full(len(points), level)]), parent)


def cut_along_levels(vertices: np.ndarray, faces: np.ndarray, field: np.ndarray, levels: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The mesh with every triangle that a level line crosses split along it.

    vertices (n, 3), faces (t, 3) int, field (n,) at the vertices, levels (k,).
    returns vertices (n', 3), faces (t', 3) (each on one side of every level, the corner order
    kept, so the orientation too), parent (t',) the input triangle of each, field (n',).
    """
    parent = np.arange(len(faces))
    for level in np.sort(np.asarray(levels, dtype=float)):
        vertices, faces, field, parent = _cut_once(vertices, faces, field, parent, float(level))
    return vertices, faces, parent, field
