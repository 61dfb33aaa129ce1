"""Every option and default of a run, in one place."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

__all__ = [
    "Metric", "Method", "Split", "Direction", "Units", "Options", "StripeSettings", "UNIT_INSUNITS", "UNIT_MM",
]


class Metric(str, Enum):
    max = "max"
    mean = "mean"


class Method(str, Enum):
    dc = "dc"
    elber = "elber"
    hoschek = "hoschek"
    gaussian = "gaussian"


class Split(str, Enum):
    adaptive = "adaptive"
    midpoint = "midpoint"


class Direction(str, Enum):
    u = "u"
    v = "v"
    auto = "auto"


class Units(str, Enum):
    mm = "mm"
    cm = "cm"
    m = "m"
    inch = "in"


# DXF $INSUNITS codes and the size of one unit in millimetres.
UNIT_INSUNITS = {Units.mm: 4, Units.cm: 5, Units.m: 6, Units.inch: 1}
UNIT_MM = {Units.mm: 1.0, Units.cm: 10.0, Units.m: 1000.0, Units.inch: 25.4}


@dataclass(frozen=True)
class StripeSettings:
    """Numerical settings of the stripe approximation (not user options)."""

    chord_fraction: float = 0.1  # directrix chord error <= this * tolerance
    max_developability_sine: float = 0.25  # above this mean residual the rulings fall back to u' = u
    length_weight: float = 0.02  # keeps rulings short where the developability cost is flat
    width_precision: float = 0.015  # adaptive search stops when the bracket is this tight (relative)
    accept_fraction: float = 0.985  # a stripe this close to the tolerance is wide enough
    deviation_levels: int = 17  # iso-curves sampled across a stripe to measure its deviation
    max_stripes: int = 2000


@dataclass(frozen=True)
class Options:
    tolerance: float = 0.5
    metric: Metric = Metric.max
    method: Method = Method.dc
    split: Split = Split.adaptive
    direction: Direction = Direction.auto
    units: Units | None = None  # None: what the file says, else mm
    formats: tuple[str, ...] = ("dxf", "svg")
    strict: bool = False
    seam_allowance: float = 0.0
    notch_spacing: float = 50.0
    gap: float = 5.0
    sheet_width: float | None = None
    sheet_length: float | None = None
    stripes: StripeSettings = field(default_factory=StripeSettings)

    @property
    def length_units(self) -> Units:
        """The units drawn into the pattern files (mm when neither the user nor the file said)."""
        return Units(self.units) if self.units is not None else Units.mm
