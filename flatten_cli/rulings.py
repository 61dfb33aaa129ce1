"""Developable rulings between two directrices, found globally by dynamic programming.

A monotone correspondence between the samples of two curves is a path through the grid of
candidate rulings (i, j), moving (i+1, j) or (i, j+1); every step is one triangle of a boundary
triangulation (Wang & Tang 2005). Every such path visits m + n - 1 rulings, so the summed cost is
a fair comparison, and the shortest path is the best non-crossing set of rulings.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .surface import Directrix

__all__ = ["Correspondence", "developability_sine", "optimal_correspondence", "parameter_correspondence",
           "parameter_path"]


@dataclass(frozen=True)
class Correspondence:
    """A monotone path of rulings between directrices c1 (index i) and c2 (index j).

    path    : (k, 2) int   from (0, 0) to (m-1, n-1), each step advancing i or j by one
    sine    : (k,) float   developability residual of each path edge
    ruling  : (k,) bool    the path edges that are rulings; the others are quadrangle diagonals
    """

    path: np.ndarray
    sine: np.ndarray
    ruling: np.ndarray
    fallback: bool

    @property
    def developability(self) -> float:
        s = self.sine[self.ruling]
        return float(s.max()) if len(s) else 0.0


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (np.cross's general broadcasting costs more than the product)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("...i,...i->...", a, a))


def developability_sine(p1: np.ndarray, t1: np.ndarray, p2: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """Sine of the angle between the tangent planes at both ends of the rulings p1 -> p2.

    p1, t1, p2, t2 : (..., 3) float  end points and unit tangents of the two directrices
    returns        : (...,) float    |n1^ x n2^| with n1 = t1 x r, n2 = t2 x r (Eq. 3, unit normals)
    """
    r = p2 - p1
    n1 = _cross(t1, r)
    n2 = _cross(t2, r)
    l1 = _norm(n1)
    l2 = _norm(n2)
    length = _norm(r)
    tiny = 1e-12 * np.maximum(length, 1e-300)
    ok = (l1 > tiny) & (l2 > tiny)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = _norm(_cross(n1, n2)) / (l1 * l2)
    # A ruling along a tangent has no tangent plane of its own; a zero-length one is no ruling.
    zero = length <= 1e-300
    return np.where(ok, np.clip(s, 0.0, 1.0), np.where(zero, 0.0, 1.0))


def _shortest_path(cost: np.ndarray) -> np.ndarray:
    """Monotone path of least summed node cost from (0, 0) to (m-1, n-1).

    cost : (m, n) float ; returns (m + n - 1, 2) int.
    Row by row, D[i, j] = S[i, j] + min_{k <= j} (D[i-1, k] - S[i, k-1]) with S the running
    sum of row i: a prefix minimum, so each row is one vectorised pass. Only the sums are carried
    from row to row; where each row was entered is worked out for all rows at once afterwards.
    """
    m, n = cost.shape
    total = np.cumsum(cost, axis=1)  # S
    before = total - cost  # S[i, k-1]
    entered = np.empty((m, n))  # D[i-1, k] - S[i, k-1]
    best = np.empty((m, n))  # its prefix minimum
    d = total[0].copy()
    for i in range(1, m):
        np.subtract(d, before[i], out=entered[i])
        np.minimum.accumulate(entered[i], out=best[i])
        np.add(total[i], best[i], out=d)
    # column k at which row i was entered: the last k <= j where the prefix minimum was taken
    came_from = np.maximum.accumulate(np.where(entered[1:] <= best[1:], np.arange(n), 0), axis=1)
    rows, starts, ends = [], [], []
    j = n - 1
    for i in range(m - 1, 0, -1):
        k = int(came_from[i - 1, j])
        rows.append(i)
        starts.append(k)
        ends.append(j)
        j = k
    rows.append(0)
    starts.append(0)
    ends.append(j)
    rows_a, starts_a, ends_a = np.array(rows[::-1]), np.array(starts[::-1]), np.array(ends[::-1])
    counts = ends_a - starts_a + 1
    first = np.repeat(np.cumsum(counts) - counts, counts)
    columns = np.repeat(starts_a, counts) + np.arange(int(counts.sum())) - first
    return np.column_stack([np.repeat(rows_a, counts), columns]).astype(np.int64)


def _ruling_mask(path: np.ndarray, sine: np.ndarray) -> np.ndarray:
    """Per sample of either curve, the path edge of least residual is its ruling."""
    mask = np.zeros(len(path), dtype=bool)
    for axis in (0, 1):
        key = path[:, axis]
        order = np.lexsort((sine, key))  # by sample, then by residual
        first = np.ones(len(order), dtype=bool)
        first[1:] = key[order][1:] != key[order][:-1]
        mask[order[first]] = True
    return mask


def _finish(c1: Directrix, c2: Directrix, path: np.ndarray, fallback: bool) -> Correspondence:
    t1, t2 = c1.tangents(), c2.tangents()
    i, j = path[:, 0], path[:, 1]
    if c1.is_point or c2.is_point:
        sine = np.zeros(len(path))  # a fan from a point is a cone: developable
    else:
        sine = developability_sine(c1.points[i], t1[i], c2.points[j], t2[j])
    return Correspondence(path, sine, _ruling_mask(path, sine), fallback)


def parameter_path(params1: np.ndarray, params2: np.ndarray) -> np.ndarray:
    """(m + n - 1, 2) int monotone path matching two sample sequences by their parameter u' = u.

    params1 : (m,) float, params2 : (n,) float, both increasing
    """
    # Merge the two parameter sequences; each merged event advances one curve.
    events = np.concatenate([params1[1:], params2[1:]])
    which = np.concatenate([np.zeros(len(params1) - 1, dtype=int), np.ones(len(params2) - 1, dtype=int)])
    steps = which[np.argsort(events, kind="stable")]
    i = np.concatenate([[0], np.cumsum(steps == 0)])
    j = np.concatenate([[0], np.cumsum(steps == 1)])
    return np.column_stack([i, j])


def parameter_correspondence(c1: Directrix, c2: Directrix) -> Correspondence:
    """The plain ruled surface u' = u: samples matched by their surface parameter."""
    return _finish(c1, c2, parameter_path(c1.params, c2.params), fallback=True)


def _diagonal_band(m: int, n: int, half: int) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (m,) of the band |j - i (n-1)/(m-1)| <= half about the arc-length-proportional match;
    the whole grid where it is that wide."""
    if 2 * half + 1 >= n:
        return np.zeros(m, dtype=np.int64), np.full(m, n - 1, dtype=np.int64)
    centre = np.rint(np.arange(m) * (n - 1) / max(m - 1, 1)).astype(np.int64)
    return centre - half, centre + half


def _banded_path(c1: Directrix, c2: Directrix, length_weight: float, lo: np.ndarray, hi: np.ndarray
                 ) -> np.ndarray | None:
    """Shortest path with rulings (i, j) restricted to lo[i] <= j <= hi[i]; None when the restriction
    decided the result (the path touches the band's edge)."""
    m, n = len(c1.points), len(c2.points)
    lo, hi = np.maximum(lo, 0), np.minimum(hi, n - 1)
    width = int((hi - lo).max()) + 1
    jj = lo[:, None] + np.arange(width)[None, :]  # (m, w): the band, row by row
    inside = (jj >= 0) & (jj < n) & (jj <= hi[:, None])
    jc = jj.clip(0, n - 1)
    t1, t2 = c1.tangents(), c2.tangents()
    p1, q1 = c1.points[:, None, :], t1[:, None, :]
    sine = developability_sine(p1, q1, c2.points[jc], t2[jc])
    length = _norm(c2.points[jc] - p1)
    scale = max(float(np.where(inside, length, np.inf).min(axis=1).mean()), 1e-300)
    # Outside the band a finite penalty above any ruling's cost: every path has m + n - 1 nodes,
    # so it never pays to leave the band, and the prefix sums stay exact (no inf - inf).
    cost = np.full((m, n), 10.0 + 2.0 * length_weight * float(length[inside].max()) / scale)
    row_of = np.broadcast_to(np.arange(m)[:, None], jj.shape)
    cost[row_of[inside], jj[inside]] = (sine + length_weight * length / scale)[inside]
    path = _shortest_path(cost)
    i, j = path[:, 0], path[:, 1]
    at_edge = ((j <= lo[i]) | (j >= hi[i])) & (j > 0) & (j < n - 1)
    return None if at_edge.any() else path


MAX_SEARCH_CELLS = 40_000_000  # (m, n) cells of the ruling search: three float arrays, under 1 GiB
COARSE_CELLS = 250_000  # (m, n) cells above which the rulings are first sought between thinned curves
COARSE_POINTS = 160  # of each thinned curve


def _plain_path(c1: Directrix, c2: Directrix, length_weight: float) -> np.ndarray:
    """Rulings rarely stray far from the arc-length-proportional match: a band around it first, and
    the whole grid only if the best path runs along the band's edge."""
    m, n = len(c1.points), len(c2.points)
    half = max(8, int(0.12 * n))
    found = _banded_path(c1, c2, length_weight, *_diagonal_band(m, n, half))  # (the whole grid where that wide)
    if found is None:
        found = _banded_path(c1, c2, length_weight, *_diagonal_band(m, n, n))
    assert found is not None
    return found


def _thinned(curve: Directrix, count: int) -> tuple[Directrix, np.ndarray]:
    """The curve through about ``count`` of its points (its ends kept), and which ones."""
    keep = np.unique(np.rint(np.linspace(0, len(curve.points) - 1, count)).astype(np.int64))
    return dataclasses.replace(curve, points=curve.points[keep], params=curve.params[keep]), keep


def _guided_path(c1: Directrix, c2: Directrix, length_weight: float) -> np.ndarray:
    """The rulings of long curves: the path between thinned copies, then a band about it on the
    curves themselves (every cell within ``half`` rows and columns of it), widened while the best
    path runs along its edge. Two closed curves whose starts lie apart match along a shifted
    diagonal, which leaves the plain search's band (an 811 x 811 search took a second each time)."""
    m, n = len(c1.points), len(c2.points)
    thin1, keep1 = _thinned(c1, COARSE_POINTS)
    thin2, keep2 = _thinned(c2, COARSE_POINTS)
    coarse = _plain_path(thin1, thin2, length_weight)
    i, j = keep1[coarse[:, 0]], keep2[coarse[:, 1]]
    # the coarse path's cells joined up (a run along one curve is a fan onto a point of the other)
    fine_i = np.concatenate([np.arange(a, b + 1) for a, b in zip(i[:-1], i[1:], strict=True)])
    fine_j = np.concatenate([np.interp(np.arange(a, b + 1), [a, b] if b > a else [a, a + 1], [c, d])
                             for a, b, c, d in zip(i[:-1], i[1:], j[:-1], j[1:], strict=True)])
    low = np.full(m, n, dtype=np.int64)
    high = np.full(m, -1, dtype=np.int64)
    np.minimum.at(low, fine_i, np.floor(fine_j).astype(np.int64))
    np.maximum.at(high, fine_i, np.ceil(fine_j).astype(np.int64))
    half = max(8, 2 * int(np.ceil(max(m, n) / COARSE_POINTS)))
    while 2 * half + 1 < n:
        # each row's reach: the path's cells within half rows of it, widened by half columns
        lo = -_sliding_max(-low, half) - half
        hi = _sliding_max(high, half) + half
        found = _banded_path(c1, c2, length_weight, lo, hi)
        if found is not None:
            return found
        half *= 2
    found = _banded_path(c1, c2, length_weight, *_diagonal_band(m, n, n))
    assert found is not None
    return found


def _sliding_max(values: np.ndarray, half: int) -> np.ndarray:
    """(m,) the largest of values[i - half : i + half + 1] for each i."""
    from scipy.ndimage import maximum_filter1d

    return maximum_filter1d(values, size=2 * half + 1, mode="nearest")


def optimal_correspondence(c1: Directrix, c2: Directrix, length_weight: float,
                           max_sine: float) -> Correspondence:
    """The monotone rulings of least summed developability residual (plus a small length term).

    Falls back to the ruled surface u' = u (the paper's choice) when even the best rulings have a
    mean residual above max_sine, i.e. no near-developable stripe joins the two curves.
    """
    m, n = len(c1.points), len(c2.points)
    if m * n > MAX_SEARCH_CELLS:
        from .errors import BudgetError

        raise BudgetError(f"the rulings between two directrices of {m} and {n} points would need "
                          f"{3 * 8 * m * n / 2**30:.1f} GiB")
    if m == 1 or n == 1:
        path = np.column_stack([np.arange(max(m, n)) * (m > 1), np.arange(max(m, n)) * (n > 1)])
        return _finish(c1, c2, path, fallback=False)
    path = _guided_path(c1, c2, length_weight) if m * n > COARSE_CELLS else _plain_path(c1, c2, length_weight)
    best = _finish(c1, c2, path, fallback=False)
    if float(best.sine[best.ruling].mean()) > max_sine:
        return parameter_correspondence(c1, c2)
    return best
