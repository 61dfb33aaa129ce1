"""A grid divided into bands of rows, each band one elastic piece as wide as the strain allows.

The grid is first thinned to the coarsest rows and columns whose triangulation stays within half
the tolerance of the input grid (the pieces are that triangulation, so -t bounds it). Bands are
then grown from the first row: the widest band whose flattening keeps every triangle within the
strain, found by bisection on its last row (a narrower band of a smooth surface never strains
more). Each band after the first holds its first row at the flat length the band before gave
that row, so the two sides of every seam between bands are equally long (no ease); a closed grid's
last band holds its last row to the first band's first row too. Both directions are tried (bands
of rows, bands of columns), and on a grid closed across its rows three starting rows; the fewest
pieces win. At the end one scale for all pieces makes the flat area equal the 3D area.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import BudgetError
from ..methods.common import grid_triangles
from .flattening import flatten_disc, set_seam_lengths
from .strain import StrainMeter, area

__all__ = ["Band", "GridBands", "coarse_grid", "grid_bands"]

DEVIATION_SHARE = 0.5  # the thinned grid's triangulation stays within this share of the tolerance
MIN_ROWS, MIN_COLUMNS = 72, 48  # kept at least (where the grid has them): bands can end at any row
MAX_VERTICES = 400_000  # a thinned grid larger than this would take minutes per band
STARTS_CLOSED = 3  # starting rows tried on a grid closed across its rows
CALIBRATION_ROUNDS = 6  # the free strain targets of caps and bands calibrated this often against the final strain
CALIBRATED = 0.03  # ... until the final strain of each kind is within this share of E
LOWERING, LOWERING_ROUNDS = 0.95, 10  # then, should no round be within E, the targets over it lowered so


@dataclass
class Band:
    """One elastic piece: rows first..last of the thinned grid.

    vertices : (n, 3) float; ids (n,) int into the thinned grid's vertex table (shared along seams)
    faces    : (t, 3) int, counter-clockwise in the (u, v) parameter plane
    flat     : (n, 2) float
    """

    first: int
    last: int
    vertices: np.ndarray
    ids: np.ndarray
    faces: np.ndarray
    flat: np.ndarray
    strain: float
    index: np.ndarray  # (rows, columns) the band vertex of each grid point
    free: np.ndarray  # (n, 2) the flattening before its seams were set
    meter: StrainMeter
    area_3d: float
    seams: tuple[tuple[str, float], ...] = ()  # ("bottom" | "top", flat length) set so far


@dataclass
class GridBands:
    bands: list[Band]
    points: np.ndarray  # (N, 3) the thinned grid's vertex table that Band.ids index
    rows: np.ndarray  # (r,) indices of the input grid's rows kept, in the band direction
    columns: np.ndarray  # (c,) the same across
    transposed: bool  # True: the bands are bands of the input grid's columns
    scale: float  # the common flat scale applied at the end


def _kept(n: int, stride: int) -> np.ndarray:
    idx = np.arange(0, n, max(1, stride))
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def _grid_deviation(points: np.ndarray, rows: np.ndarray, columns: np.ndarray) -> float:
    """The largest distance between the thinned grid's triangulation and the input grid's, both ways."""
    from ..distance import TriangleSearch

    coarse = grid_triangles(points[np.ix_(rows, columns)])
    fine = grid_triangles(points)
    covered = TriangleSearch(coarse).distances(points.reshape(-1, 3))
    probes = np.concatenate([coarse, 0.5 * (coarse + np.roll(coarse, -1, axis=1)),
                             coarse.mean(axis=1, keepdims=True)], axis=1).reshape(-1, 3)
    hugged = TriangleSearch(fine).distances(probes)
    return float(max(covered.max(), hugged.max()))


def coarse_grid(points: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The rows and columns of a (nv, nu, 3) grid to keep, and their triangulation's measured
    deviation from the grid's (at most DEVIATION_SHARE x tolerance where the grid allows)."""
    nv, nu, _ = points.shape
    sv, su = max(1, (nv - 1) // MIN_ROWS), max(1, (nu - 1) // MIN_COLUMNS)
    while True:
        rows, columns = _kept(nv, sv), _kept(nu, su)
        deviation = _grid_deviation(points, rows, columns) if (sv, su) != (1, 1) else 0.0
        if deviation <= DEVIATION_SHARE * tolerance or (sv, su) == (1, 1):
            break
        sv, su = max(1, sv // 2), max(1, su // 2)
    if len(rows) * len(columns) > MAX_VERTICES:
        raise BudgetError(f"--max-strain needs {len(rows)} x {len(columns)} grid points to stay within the "
                          f"tolerance {tolerance:g}; at most {MAX_VERTICES} are flattened: give a larger -t")
    return rows, columns, deviation


class _Grid:
    """The thinned grid as vertex ids and the triangles of any band of its rows."""

    def __init__(self, points: np.ndarray, closed_u: bool, closed_v: bool):
        self.points = points
        self.nr, self.nc, _ = points.shape
        self.closed_u, self.closed_v = closed_u, closed_v
        size = float(np.linalg.norm(np.ptp(points.reshape(-1, 3), axis=0)))
        eps = 1e-9 * max(size, 1e-300)
        self.pole_rows = np.linalg.norm(points - points[:, :1], axis=2).max(axis=1) <= eps
        self.pole_columns = np.linalg.norm(points - points[:1], axis=2).max(axis=0) <= eps
        ids = np.arange(self.nr * self.nc).reshape(self.nr, self.nc)
        if closed_u:
            ids[:, -1] = ids[:, 0]
        if closed_v:
            ids[-1] = ids[0]
        ids[self.pole_rows] = ids[self.pole_rows][:, :1]
        ids[:, self.pole_columns] = ids[:1, self.pole_columns]
        self.ids = ids  # (nr, nc) global vertex id: one id per 3D point, seams shared
        self.flattened: dict[tuple[int, int], Band] = {}

    def band(self, first: int, last: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(vertices, global ids, faces, index) of rows first..last: poles welded, a closed
        direction left cut open along its seam (a disc); index (n, nc) the vertex of each grid point."""
        n = last - first + 1
        local = np.arange(n * self.nc).reshape(n, self.nc)
        poles = self.pole_rows[first:last + 1]
        local[poles] = local[poles][:, :1]
        local[:, self.pole_columns] = local[:1, self.pole_columns]
        if self.closed_u and poles.sum() == 1:  # a cap: a disc around its pole, not slit open to it
            local[:, -1] = local[:, 0]
        a, b, c, d = local[:-1, :-1].ravel(), local[:-1, 1:].ravel(), local[1:, :-1].ravel(), local[1:, 1:].ravel()
        faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
        faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
        used, faces = np.unique(faces, return_inverse=True)
        vertices = self.points[first:last + 1].reshape(-1, 3)[used]
        index = np.searchsorted(used, local)
        return vertices, self.ids[first:last + 1].ravel()[used], faces.reshape(-1, 3), index


def _row_order(index: np.ndarray, k: int) -> np.ndarray:
    """A band's vertices along its k-th row, in column order, each once (a closed row, round a
    cap, ends where it began)."""
    row = index[k]
    _, keep = np.unique(row, return_index=True)
    order = row[np.sort(keep)]
    return np.append(order, order[0]) if len(row) > 2 and row[0] == row[-1] else order


def _polyline_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def _row_length(flat: np.ndarray, order: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(flat[order], axis=0), axis=1).sum())


class _Grower:
    def __init__(self, grid: _Grid, targets: tuple[float, float], capped: tuple[bool, bool] = (False, False)):
        self.grid = grid
        self.capped = capped  # the first / last row closed by an exact cap: held at its 3D length
        self.targets = targets  # the free strain allowed to a cap (a band around a pole) and to a band

    def _fits(self, band: Band) -> bool:
        return band.strain <= self.targets[0 if self._is_cap(band) else 1]

    def flatten(self, first: int, last: int) -> Band:
        """The band of rows first..last flattened freely, judged at the scale of its 3D area (the
        grid keeps every free band it flattened: the calibration rounds ask for many again)."""
        known = self.grid.flattened.get((first, last))
        if known is not None:
            return dataclasses.replace(known, seams=())
        band = self._flatten(first, last)
        self.grid.flattened[(first, last)] = band
        return dataclasses.replace(band)

    def _flatten(self, first: int, last: int) -> Band:
        vertices, ids, faces, index = self.grid.band(first, last)
        meter = StrainMeter(vertices, faces)
        area_3d = area(vertices, faces)
        try:
            flat = flatten_disc(vertices, faces)
        except (RuntimeError, ValueError, np.linalg.LinAlgError):
            flat = np.full((len(vertices), 2), np.nan)
        band = Band(first, last, vertices, ids, faces, flat, 0.0, index, flat, meter, area_3d)
        band.strain = meter.worst(flat * np.sqrt(area_3d / max(area(flat, faces), 1e-300)))
        return band

    def grow(self, cap: int | None = None) -> list[Band] | None:
        """Free bands from the first row on, each the widest within the target strain (bisection on
        its last row), then sewn: every seam set on both sides to the mean of its two free flat
        lengths (a closed grid's last band to its first too)."""
        last_row = self.grid.nr - 1
        bands: list[Band] = []
        first = 0
        width = None
        while first < last_row:
            best = self._widest(first, last_row, width)
            width = best.last - best.first
            bands.append(best)
            first = best.last
            if cap is not None and len(bands) > cap and first < last_row:
                return None  # more pieces than another way already needs
        for k in range(1, len(bands)):
            bands[k - 1], bands[k] = self._sewn(bands[k - 1], bands[k])
        points = self.grid.points
        if self.capped[0]:
            bands[0] = _with_seam(bands[0], "bottom", _polyline_length(points[0]), self.grid)
        if self.capped[1]:
            bands[-1] = _with_seam(bands[-1], "top", _polyline_length(points[-1]), self.grid)
        if self.grid.closed_v and len(bands) > 1:
            bands[-1], bands[0] = self._sewn(bands[-1], bands[0])
        return bands

    def _widest(self, first: int, last_row: int, guess: int | None) -> Band:
        """The widest band from row first within its target: bisection, bracketed from the width of
        the band before (neighbouring bands are about as wide), so a band takes a few flattenings."""
        narrowest = self.flatten(first, first + 1)
        if not self._fits(narrowest) or first + 1 == last_row:
            return narrowest
        best, lo, hi = narrowest, first + 2, last_row  # best fits; the answer's last row is in [lo - 1, hi]
        if guess is not None and guess > 1:
            step = max(1, guess // 4)
            probe = min(first + guess, last_row)
            while lo <= probe <= hi:
                band = self.flatten(first, probe)
                if self._fits(band):
                    best, lo = band, probe + 1
                    probe = min(probe + step, hi)
                    if probe < lo:
                        break
                else:
                    hi = probe - 1
                    break
        while lo <= hi:
            mid = (lo + hi) // 2
            band = self.flatten(first, mid)
            if self._fits(band):
                best, lo = band, mid + 1
            else:
                hi = mid - 1
        return best

    def _sewn(self, before: Band, band: Band) -> tuple[Band, Band]:
        """The two bands with the seam between them set to the mean of their flat lengths."""
        if self.grid.pole_rows[band.first] or not np.isfinite(band.strain):
            return before, band
        ends = (_row_length(before.flat, _row_order(before.index, -1)),
                _row_length(band.flat, _row_order(band.index, 0)))
        # the side with more area moves less, so that sewing keeps the flat area (to first order): a
        # band's area follows half the change of each seam's log scale, a cap's (only scaled) all of it
        w0 = before.area_3d * (2.0 if self._is_cap(before) else 1.0)
        w1 = band.area_3d * (2.0 if self._is_cap(band) else 1.0)
        length = float(np.exp((w0 * np.log(ends[0]) + w1 * np.log(ends[1])) / (w0 + w1)))
        return _with_seam(before, "top", length, self.grid), _with_seam(band, "bottom", length, self.grid)

    def _is_cap(self, band: Band) -> bool:
        return bool(self.grid.pole_rows[band.first] or self.grid.pole_rows[band.last])


def _with_seam(band: Band, side: str, length: float, grid: _Grid) -> Band:
    """A copy of the band with one seam at the given flat length (the other seam, where it has
    been set, kept at its length)."""
    lengths = dict(band.seams)
    lengths[side] = length
    seams = [(_row_order(band.index, 0 if name == "bottom" else -1), value) for name, value in lengths.items()
             if not grid.pole_rows[band.first if name == "bottom" else band.last]]
    with np.errstate(all="ignore"):
        flat = set_seam_lengths(band.free, seams)
    strain = band.meter.worst(flat)
    return dataclasses.replace(band, flat=flat, strain=strain, seams=tuple(lengths.items()))


def _common_scale(bands: list[Band], exact_area: float = 0.0) -> float:
    """The one scale for every flat piece that makes the flat area the 3D area (seams stay equal);
    exact_area: the area of exact pieces (caps) that take the scale too."""
    flat = [b for b in bands if np.all(np.isfinite(b.flat))]  # a band whose flattening failed takes no part
    a2 = sum(area(b.flat, b.faces) for b in flat) + exact_area
    return float(np.sqrt((sum(b.area_3d for b in flat) + exact_area) / max(a2, 1e-300)))


def _one_direction(points: np.ndarray, closed_u: bool, closed_v: bool, strain: float,
                   transposed: bool, rows: np.ndarray, columns: np.ndarray, cap: int | None,
                   capped: tuple[float, float] = (0.0, 0.0)) -> GridBands | None:
    starts = [0]
    if closed_v:
        n = points.shape[0] - 1
        starts = sorted({round(k * n / STARTS_CLOSED) for k in range(STARTS_CLOSED)})
    best: GridBands | None = None
    for start in starts:
        grid_points, kept = points, rows
        if start:
            order = np.concatenate([np.arange(start, len(points) - 1), np.arange(0, start + 1)])
            grid_points, kept = points[order], rows[order]
        grid = _Grid(grid_points, closed_u, closed_v)
        targets = [strain, strain]
        chosen: GridBands | None = None
        bands: list[Band] | None = None
        for round_ in range(CALIBRATION_ROUNDS + LOWERING_ROUNDS):
            grower = _Grower(grid, (targets[0], targets[1]), (capped[0] > 0, capped[1] > 0))
            bands = grower.grow(cap)
            if bands is None:
                break
            scale = _common_scale(bands, sum(capped))
            for b in bands:
                b.flat = b.flat * scale
                b.strain = b.meter.worst(b.flat)
            result = GridBands(bands, grid_points.reshape(-1, 3), kept, columns, transposed, scale)
            worst = [max((b.strain for b in bands if grower._is_cap(b) == is_cap), default=None)
                     for is_cap in (True, False)]
            if chosen is None or _better(result, chosen, strain):
                chosen = result
            within = max(b.strain for b in bands) <= strain
            if round_ >= CALIBRATION_ROUNDS - 1:
                if within:
                    break
                # no round within yet: lower the targets of whichever kind is over until one is
                targets = [t * LOWERING if w is not None and w > strain else t
                           for t, w in zip(targets, worst, strict=True)]
                continue
            # sewing and the common scale move the strain a little: the free targets follow
            changed = False
            for k, w in enumerate(worst):
                if w is not None and np.isfinite(w) and not (1.0 - CALIBRATED) * strain <= w <= strain:
                    aim = (1.0 - 0.5 * CALIBRATED) * strain
                    targets[k] = float(np.clip(targets[k] + (aim - w), 0.25 * strain, 2.0 * strain))
                    changed = True
            if not changed:
                break
        if chosen is not None and (best is None or _better(chosen, best, strain)):
            best = chosen
            if max(b.strain for b in best.bands) <= strain:
                cap = len(best.bands)
    return best


def _better(a: GridBands, b: GridBands, strain: float) -> bool:
    """Within the strain first, then fewer pieces, then the smaller largest strain."""
    def key(r: GridBands) -> tuple[bool, int, float]:
        worst = max(x.strain for x in r.bands)
        return worst > strain, len(r.bands), worst

    return key(a) < key(b)


def grid_bands(points: np.ndarray, closed_u: bool, closed_v: bool, strain: float, tolerance: float,
               directions: tuple[str, ...] = ("v", "u"), capped: tuple[float, float] = (0.0, 0.0)) -> GridBands:
    """Elastic bands over a (nv, nu, 3) grid: bands of rows ("v") and of columns ("u") are tried,
    and the one with fewer pieces (then the smaller largest strain) is kept.

    capped: the areas of exact planar caps closing the first and the last row (0: none); the bands
    then keep those rows at their 3D length, and only bands of rows are tried."""
    if any(capped):
        directions = ("v",)
    rows, columns, _ = coarse_grid(points, tolerance)
    thin = points[np.ix_(rows, columns)]
    results: list[GridBands | None] = []
    for direction in directions:
        done = [r for r in results if r is not None and max(b.strain for b in r.bands) <= strain]
        cap = min((len(r.bands) for r in done), default=None)
        if direction == "v":
            results.append(_one_direction(thin, closed_u, closed_v, strain, False, rows, columns, cap, capped))
        else:
            results.append(_one_direction(thin.transpose(1, 0, 2), closed_v, closed_u, strain, True,
                                          columns, rows, cap))
    best = results[0]
    for r in results[1:]:
        if r is not None and (best is None or _better(r, best, strain)):
            best = r
    assert best is not None
    return best
