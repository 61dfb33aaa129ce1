"""The stripe approximation: developable stripes between iso-curves, their true deviation from
the surface, and the splitting of the parameter range (adaptive or the paper's bisection)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .distance import points_to_triangles
from .errors import OptionsError
from .options import Metric, Split, StripeSettings
from .progress import report
from .rulings import Correspondence, optimal_correspondence, parameter_correspondence, parameter_path
from .surface import Directrix, GridSurface
from .unroll import strip_triangles

if TYPE_CHECKING:
    from .options import Options

__all__ = ["Stripe", "StripeBuilder", "approximate", "widen_remainder"]


@dataclass(eq=False)
class Stripe:
    """A developable stripe between two directrices, with its measured deviation."""

    lower: Directrix
    upper: Directrix
    v_range: tuple[float, float]  # on a closed surface the last upper level is the first curve
    rulings: Correspondence
    max_deviation: float
    mean_deviation: float

    def triangles_3d(self) -> np.ndarray:
        """(t, 3, 3) float corners of the stripe's triangles."""
        tri, _ = strip_triangles(self.rulings.path, len(self.lower.points))
        return np.vstack([self.lower.points, self.upper.points])[tri]


class StripeBuilder:
    """Builds and measures stripes of one surface, sharing each directrix between neighbours."""

    def __init__(self, surface: GridSurface, tolerance: float, settings: StripeSettings, margin: float = 0.0,
                 ruled: bool = False):
        self.surface = surface
        self.ruled = ruled  # True: plain ruled stripes u' = u (Elber), no developability search
        self.tolerance = tolerance
        # Widths are chosen within tolerance - margin, leaving room for the grid's own
        # interpolation error, so the stripes are within tolerance of the spline and of the grid.
        self.budget = tolerance - margin if margin < 0.5 * tolerance else tolerance
        self.settings = settings
        v0, v1 = surface.v_range
        probe = np.linspace(v0, v1, 33)
        chord = settings.chord_fraction * tolerance
        self.count = max(9, surface.required_count(probe, chord))
        longest = max(c.length for c in surface.curves(probe, counts=np.full(len(probe), 64)))
        # Surface samples for the deviation, denser than the directrices, in arc length.
        self.sample_spacing = max(longest, 1e-300) / (settings.sample_density * (self.count - 1))
        self._directrices: dict[float, Directrix] = {}
        self.builds = 0

    def directrix(self, level: float) -> Directrix:
        v0, v1 = self.surface.v_range
        if self.surface.closed_v and abs(level - v1) <= 1e-12 * (v1 - v0):
            level = v0  # the closing level is the first one: one curve, one set of vertices
        found = self._directrices.get(level)
        if found is None:
            found = self.surface.directrix(level, self.count)
            self._directrices[level] = found
        return found

    def build(self, vb: float, ve: float, enough: float | None = None) -> Stripe:
        """The stripe between the levels, measured (deviation; enough: see there)."""
        self.builds += 1
        lower, upper = self.directrix(vb), self.directrix(ve)
        s = self.settings
        if self.ruled:
            rulings = parameter_correspondence(lower, upper)
        else:
            rulings = optimal_correspondence(lower, upper, s.length_weight, s.max_developability_sine)
        stripe = Stripe(lower, upper, (vb, ve), rulings, 0.0, 0.0)
        stripe.max_deviation, stripe.mean_deviation = self.deviation(stripe, enough)
        return stripe

    def deviation(self, stripe: Stripe, enough: float | None = None) -> tuple[float, float]:
        """(max, mean) distance between the surface and the stripe over the stripe's range.

        max is taken both ways: dense surface samples to the stripe's triangles, and points on the
        stripe's rulings and triangles to the surface (exact point-triangle): a mesh's own facets
        where the surface has them (SectionSurface.distances_to_surface), else the surface samples
        triangulated.
        mean is over the surface samples (the paper's Eq. 4 as a distance).
        With `enough`, a stripe whose surface samples alone lie farther than that is not measured
        the other way: its max is then only the first way's (a stripe too wide, to be narrowed).
        """
        vb, ve = stripe.v_range
        levels = self.surface.curves(np.linspace(vb, ve, self.settings.deviation_levels), spacing=self.sample_spacing)
        samples = np.vstack([c.points for c in levels])
        tri = stripe.triangles_3d()
        to_stripe = points_to_triangles(samples, tri)
        if enough is not None and to_stripe.max() > enough:
            return float(to_stripe.max()), float(to_stripe.mean())
        # Points on the stripe: along every path edge and at the triangle centroids.
        path = stripe.rulings.path
        a, b = stripe.lower.points[path[:, 0]], stripe.upper.points[path[:, 1]]
        t = np.linspace(0.0, 1.0, 5)[1:-1]
        on_rulings = (a[:, None, :] * (1 - t)[None, :, None] + b[:, None, :] * t[None, :, None]).reshape(-1, 3)
        on_stripe = np.vstack([on_rulings, tri.mean(axis=1)])
        own = getattr(self.surface, "distances_to_surface", None)  # a mesh: its own facets
        if own is not None:
            to_surface = own(on_stripe)
        else:
            # Every other level is enough for the surface's triangulation: its chord error across
            # the stripe stays far below the spacing-limited error along it.
            coarse = levels[::2] if len(levels) % 2 else levels
            surface_tri = np.concatenate([_band_triangles(c1, c2) for c1, c2 in zip(coarse[:-1], coarse[1:],
                                                                                    strict=True)])
            to_surface = points_to_triangles(on_stripe, surface_tri)
        return float(max(to_stripe.max(), to_surface.max())), float(to_stripe.mean())


def _band_triangles(c1: Directrix, c2: Directrix) -> np.ndarray:
    """(t, 3, 3) triangles joining two sampled iso-curves by their surface parameter."""
    path = parameter_path(c1.params, c2.params)  # only the triangles: no developability needed
    tri, _ = strip_triangles(path, len(c1.points))
    return np.vstack([c1.points, c2.points])[tri]


class TooManyStripes(Exception):
    """Raised internally when a direction already needs more stripes than the best so far."""


def _measure(stripe: Stripe, metric: Metric) -> float:
    return stripe.max_deviation if metric == Metric.max else stripe.mean_deviation


def _adaptive(builder: StripeBuilder, metric: Metric, cap: int | None) -> list[Stripe]:
    """From one end, the widest stripe within tolerance, then the next: the fewest stripes when
    the deviation grows with the width. The deviation grows about with the square of the width,
    which predicts the width; every prediction is confirmed by measuring."""
    s = builder.settings
    tol = builder.budget
    v0, v_end = builder.surface.v_range
    span = v_end - v0
    min_width = span * 1e-5
    stripes: list[Stripe] = []
    v = v0
    guess = span / 32
    while v < v_end - 1e-12 * span:
        room = v_end - v
        w = min(guess, room)
        ok_w, ok = 0.0, None
        bad_w = np.inf
        last = None
        for _ in range(30):
            ve = v_end if w >= room * (1 - 1e-12) else v + w
            stripe = builder.build(v, ve, tol if metric == Metric.max else None)
            last = stripe
            d = _measure(stripe, metric)
            if d <= tol:
                ok_w, ok = w, stripe
                if ve == v_end or d >= s.accept_fraction * tol:
                    break
            else:
                bad_w = w
                if w <= min_width:
                    break
            if np.isfinite(bad_w) and bad_w - ok_w <= s.width_precision * bad_w:
                break
            target = tol * (1 + s.accept_fraction) / 2
            w_next = w * np.sqrt(target / d) if d > 0 else 4 * w
            w_next = min(w_next, room)
            if w_next >= bad_w or w_next <= ok_w:
                w_next = 0.5 * (ok_w + bad_w) if np.isfinite(bad_w) else 2 * w
            w = max(min(w_next, room), min_width)
        if ok is None:
            ok = last  # the tolerance is below what this surface allows here: keep, marked outside
            assert ok is not None
            ok.max_deviation, ok.mean_deviation = builder.deviation(ok)  # both ways, for the report
            ok_w = ok.v_range[1] - v
        stripes.append(ok)
        report("stripes", f"{len(stripes)} so far, {100.0 * (v + ok_w - v0) / span:.0f} % of the surface")
        if len(stripes) > s.max_stripes:
            raise OptionsError(f"a tolerance of {builder.tolerance:g} needs more than {s.max_stripes} stripes "
                               "on this surface; choose a larger tolerance")
        if cap is not None:
            # Another direction already needs `cap` stripes: give up as soon as this one is sure
            # to need more, judged from the share of the range the first stripes covered.
            covered = (ok.v_range[1] - v0) / span if ok.v_range[1] != v0 else 1.0
            projected = len(stripes) / max(covered, 1e-12)
            if len(stripes) > cap or projected > 3 * cap or (len(stripes) >= 3 and projected > 1.5 * cap):
                raise TooManyStripes
        v = ok.v_range[1]
        # The next stripe starts from this one's width, corrected by how close it came to the target.
        d_ok = _measure(ok, metric)
        target = tol * (1 + s.accept_fraction) / 2
        guess = ok_w * float(np.clip(np.sqrt(target / d_ok), 0.8, 1.25)) if d_ok > 0 else 2 * ok_w
    return _without_final_sliver(builder, metric, stripes)


REMAINDER_STEPS = 6  # bisection steps moving the border before a thin last stripe (widen_remainder)
SLIVER_FRACTION = 0.25  # a last stripe narrower than this share of the one before is merged into it


def _without_final_sliver(builder: StripeBuilder, metric: Metric, stripes: list[Stripe]) -> list[Stripe]:
    """The widest-first walk leaves whatever remains to the last stripe, sometimes a sliver (a run
    that stops just short of a junction). The last two then share their range equally: each is
    narrower than the one before was, so within tolerance (confirmed by measuring), and no piece
    is a thread too thin to cut, sew or align with its neighbours."""
    if len(stripes) < 2:
        return stripes
    (a, b), (_, c) = stripes[-2].v_range, stripes[-1].v_range
    if c - b >= SLIVER_FRACTION * (b - a):
        return stripes
    middle = 0.5 * (a + c)
    pair = [builder.build(a, middle), builder.build(middle, c)]
    if all(_measure(p, metric) <= builder.budget for p in pair):
        return stripes[:-2] + pair
    return stripes


def _midpoint(builder: StripeBuilder, metric: Metric, cap: int | None) -> list[Stripe]:
    """The paper's Eq. 5: bisect every stripe outside tolerance."""
    v0, v1 = builder.surface.v_range
    min_width = (v1 - v0) * 1e-5
    done: list[Stripe] = []
    todo = [(v0, v1)]
    while todo:
        vb, ve = todo.pop()
        stripe = builder.build(vb, ve)
        if _measure(stripe, metric) <= builder.budget or ve - vb <= min_width:
            done.append(stripe)
            if cap is not None and len(done) > cap:
                raise TooManyStripes
        else:
            vm = 0.5 * (vb + ve)
            todo += [(vm, ve), (vb, vm)]
    return sorted(done, key=lambda st: st.v_range[0])


SPLITTERS: dict[Split, Callable[[StripeBuilder, Metric, int | None], list[Stripe]]] = {
    Split.adaptive: _adaptive,
    Split.midpoint: _midpoint,
}


def approximate(surface: GridSurface, tolerance: float, metric: Metric, split: Split,
                settings: StripeSettings, cap: int | None = None, margin: float = 0.0) -> list[Stripe] | None:
    """Stripes covering the surface along v; None if more than `cap` stripes would be needed."""
    builder = StripeBuilder(surface, tolerance, settings, margin if metric == Metric.max else 0.0)
    try:
        return SPLITTERS[split](builder, metric, cap)
    except TooManyStripes:
        return None


def widen_remainder(surface: Any, stripes: list[Stripe], options: Options, margin: float) -> list[Stripe]:
    """The stripes of a run of sections (a band, a cap), without a thin remainder at the far end.

    The adaptive split leaves what is left at the end as a stripe of its own. At a cap's end that
    can be a sliver along the rim, before a junction a thread of a ring, so thin that all of its
    boundary lies within a seam's tolerance of its neighbours. A remainder narrower than half the
    stripe before it, or than the tolerance, is merged into that stripe where the two stay within
    tolerance; else the border between a thin last stripe and the one before it moves back, found
    by bisection (REMAINDER_STEPS stripes measured), as far as the last stripe stays within
    tolerance.
    """
    if len(stripes) < 2:
        return stripes
    before, last = stripes[-2], stripes[-1]
    vb, border, ve = before.v_range[0], last.v_range[0], last.v_range[1]
    thin = ve - border < 0.5 * (border - vb)
    if not thin and ve - border >= options.tolerance:
        return stripes
    exact = options.metric == Metric.max
    builder = StripeBuilder(surface, options.tolerance, options.stripes, margin if exact else 0.0)
    s = options.stripes

    def stripe(lower: Any, upper: Any) -> Stripe | None:
        rulings = optimal_correspondence(lower, upper, s.length_weight, s.max_developability_sine)
        made = Stripe(lower, upper, (lower.level, upper.level), rulings, 0.0, 0.0)
        made.max_deviation, made.mean_deviation = builder.deviation(made)
        return made if (made.max_deviation if exact else made.mean_deviation) <= builder.budget else None

    merged = stripe(before.lower, last.upper)
    if merged is not None:
        return stripes[:-2] + [merged]
    if not thin:  # two narrow stripes of about one width: moving the border would thin the other
        return stripes
    good, bad = border, 0.5 * (vb + ve)  # the last stripe is within tolerance from `good` on
    found = last
    for _ in range(REMAINDER_STEPS):
        middle = 0.5 * (good + bad)
        trial = stripe(builder.directrix(middle), last.upper)
        good, bad, found = (middle, bad, trial) if trial is not None else (good, middle, found)
    if found is last:
        return stripes
    first = stripe(before.lower, found.lower)
    return stripes[:-2] + [first, found] if first is not None else stripes
