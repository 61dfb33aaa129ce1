"""From stripes to flat pieces: unroll each stripe exactly, and cut it along rulings where its
flat image would overlap itself."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from .model import PieceStats
from .stripes import Stripe
from .unroll import strip_triangles, unroll_strip

__all__ = ["StripPiece", "stripe_pieces"]


@dataclass
class StripPiece:
    """A flat piece before layout, with its vertices named by directrix.

    source : (n, 2) int  (0 = lower, 1 = upper directrix, sample index) of each piece vertex
    flat   : (n, 2) float
    """

    stripe: Stripe
    source: np.ndarray
    flat: np.ndarray
    triangles: np.ndarray
    outline: np.ndarray
    rulings: np.ndarray
    stats: PieceStats


def _triangle_areas_3d(p: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def _triangle_areas_2d(p: np.ndarray) -> np.ndarray:
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


class _Strip:
    """The unrolled stripe, from which pieces are taken as runs of consecutive rulings."""

    def __init__(self, stripe: Stripe, tolerance: float, metric_max: bool):
        self.stripe = stripe
        a, b = stripe.lower.points, stripe.upper.points
        self.a, self.b = a, b
        self.m = len(a)
        path = stripe.rulings.path
        length = np.linalg.norm(a[path[:, 0]] - b[path[:, 1]], axis=1)
        alive = np.flatnonzero(length > 1e-9 * max(float(length.max()), 1e-300))
        # Zero-length rulings at the ends (curves meeting at a pole) carry no area.
        self.k0, self.k1 = int(alive[0]), int(alive[-1])
        self.path = path
        self.sine = stripe.rulings.sine
        self.is_ruling = stripe.rulings.ruling
        self.flat = unroll_strip(a, b, path[self.k0 : self.k1 + 1])
        self.tolerance = tolerance
        self.within = (stripe.max_deviation if metric_max else stripe.mean_deviation) <= tolerance

    def piece_arrays(self, ka: int, kb: int):
        """Local vertices, triangles and outline of the rulings ka..kb (path indices)."""
        sub = self.path[ka : kb + 1]
        ia, ja = sub[0]
        ib, jb = sub[-1]
        a_idx = np.arange(ia, ib + 1)
        b_idx = np.arange(ja, jb + 1)
        na = len(a_idx)
        source = np.vstack([np.column_stack([np.zeros(na, int), a_idx]),
                            np.column_stack([np.ones(len(b_idx), int), b_idx])])
        flat = np.vstack([self.flat[a_idx], self.flat[self.m + b_idx]])
        local = sub - [ia, ja]
        tri, _ = strip_triangles(local, na)
        outline = np.concatenate([np.arange(na), na + np.arange(len(b_idx))[::-1]])
        return source, flat, tri, outline, local

    def simple(self, ka: int, kb: int) -> bool:
        _, flat, _, outline, _ = self.piece_arrays(ka, kb)
        ring = flat[outline]
        return bool(shapely.is_simple(shapely.linearrings(ring))) if len(ring) >= 3 else True

    def pieces(self) -> list[StripPiece]:
        ka, end = self.k0, self.k1
        if self.simple(ka, end):
            return [self.make(ka, end)]
        cuts = np.flatnonzero(self.is_ruling)
        out = []
        while ka < end:
            if self.simple(ka, end):
                out.append(self.make(ka, end))
                break
            options = cuts[(cuts > ka) & (cuts < end)]
            lo, hi = 0, len(options) - 1
            best = options[0] if len(options) else end
            while lo <= hi:  # longest run from ka whose flat image is simple
                mid = (lo + hi) // 2
                if self.simple(ka, int(options[mid])):
                    best, lo = options[mid], mid + 1
                else:
                    hi = mid - 1
            out.append(self.make(ka, int(best)))
            ka = int(best)
        return out

    def make(self, ka: int, kb: int) -> StripPiece:
        source, flat, tri, outline, local = self.piece_arrays(ka, kb)
        pts3 = np.where(source[:, :1] == 0, self.a[np.minimum(source[:, 1], self.m - 1)],
                        self.b[np.minimum(source[:, 1], len(self.b) - 1)])
        rows = slice(ka, kb + 1)
        ruling_nodes = np.flatnonzero(self.is_ruling[rows])
        na = int(local[-1, 0]) + 1
        rulings = np.column_stack([local[ruling_nodes, 0], na + local[ruling_nodes, 1]])
        rulings = _bend_lines(flat, rulings)
        stats = self._stats(pts3, flat, tri, local, na, self.sine[rows], self.is_ruling[rows], len(ruling_nodes))
        return StripPiece(self.stripe, source, flat, tri, outline, rulings, stats)

    def _stats(self, pts3, flat, tri, local, na, sine, is_ruling, n_rulings) -> PieceStats:
        l3 = np.concatenate([np.linalg.norm(pts3[tri[:, p]] - pts3[tri[:, q]], axis=1)
                             for p, q in ((0, 1), (1, 2), (2, 0))])
        l2 = np.concatenate([np.linalg.norm(flat[tri[:, p]] - flat[tri[:, q]], axis=1)
                             for p, q in ((0, 1), (1, 2), (2, 0))])
        live = l3 > 0
        edge_strain = float(np.max(np.abs(l2[live] - l3[live]) / l3[live])) if live.any() else 0.0
        # The other diagonal of each quadrangle (two triangles sharing a non-ruling path edge).
        k = np.arange(1, len(local) - 1)
        k = k[~is_ruling[k]]
        def vertex(node, prev_or_next):
            step_a = local[prev_or_next, 0] != local[node, 0]
            return np.where(step_a, local[prev_or_next, 0], na + local[prev_or_next, 1])
        diag_strain = 0.0
        if len(k):
            p, q = vertex(k, k - 1), vertex(k, k + 1)
            d3 = np.linalg.norm(pts3[p] - pts3[q], axis=1)
            d2 = np.linalg.norm(flat[p] - flat[q], axis=1)
            ok = d3 > 0
            if ok.any():
                diag_strain = float(np.max(np.abs(d2[ok] - d3[ok]) / d3[ok]))
        st = self.stripe
        return PieceStats(
            v_range=(float(st.v_range[0]), float(st.v_range[1])),
            max_deviation=float(st.max_deviation),
            mean_deviation=float(st.mean_deviation),
            area_3d=float(_triangle_areas_3d(pts3[tri]).sum()),
            area_flat=float(np.abs(_triangle_areas_2d(flat[tri])).sum()),
            max_edge_strain=edge_strain,
            developability=float(sine[is_ruling].max()) if is_ruling.any() else 0.0,
            diagonal_strain=diag_strain,
            within_tolerance=bool(self.within),
            rulings=int(n_rulings),
            ruled_fallback=bool(st.rulings.fallback),
        )


BEND_LINES = 40  # rulings drawn per piece: enough to bend along, few enough to read


def _bend_lines(flat: np.ndarray, rulings: np.ndarray) -> np.ndarray:
    """The rulings to draw: about BEND_LINES of them, evenly spaced along the piece, both ends kept.

    flat : (n, 2) float ; rulings : (r, 2) int, in strip order ; returns (<= r, 2) int
    """
    if len(rulings) <= BEND_LINES:
        return rulings
    mid = 0.5 * (flat[rulings[:, 0]] + flat[rulings[:, 1]])
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(mid, axis=0), axis=1))])
    marks = np.linspace(0.0, along[-1], BEND_LINES)
    keep = np.unique(np.clip(np.searchsorted(along, marks), 0, len(rulings) - 1))
    return rulings[keep]


def stripe_pieces(stripe: Stripe, tolerance: float, metric_max: bool = True) -> list[StripPiece]:
    """The flat pieces of one stripe: one, or several where its image would overlap itself."""
    return _Strip(stripe, tolerance, metric_max).pieces()
