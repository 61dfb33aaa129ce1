"""Every option and default of a run, in one place."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

__all__ = [
    "Metric", "Method", "Split", "Direction", "Prefer", "Axis", "Seam", "Division", "Units", "Options",
    "StripeSettings",
    "UNIT_INSUNITS", "UNIT_MM",
    "Layout", "DxfFlavor", "PatternSettings", "NestSettings", "MethodSettings", "CheckSettings", "parse_grain",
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


class Prefer(str, Enum):
    """What --direction auto weighs between the two families of directrices."""

    pieces = "pieces"  # fewer stripes (fewer seams to sew)
    material = "material"  # less roll: the pieces' convex hulls, grown by the allowance and half the gap


class Axis(str, Enum):
    """The slicing axis of mesh cross-sections; auto: the longest principal axis of the surface."""

    x = "x"
    y = "y"
    z = "z"
    auto = "auto"


class Seam(str, Enum):
    """Where closed sections are cut open: the side their seam runs along."""

    plus_x = "+x"
    minus_x = "-x"
    plus_y = "+y"
    minus_y = "-y"
    plus_z = "+z"
    minus_z = "-z"


class Division(str, Enum):
    """How a mesh is divided: sections along one axis (smooth bodies), level sets of a harmonic
    field (a body without branches, bent or not), pieces grown over its simplified facets (any
    mesh), or auto: the stripes that serve with the fewest pieces, facets elsewhere."""

    auto = "auto"
    sections = "sections"
    field = "field"
    facets = "facets"


class Units(str, Enum):
    mm = "mm"
    cm = "cm"
    m = "m"
    inch = "in"


class Layout(str, Enum):
    rows = "rows"  # shelves, tallest first: fast, predictable
    nest = "nest"  # spyrrow (sparrow) strip packing: free rotations, much less waste


class DxfFlavor(str, Enum):
    r2010 = "r2010"  # LWPOLYLINE, named layers
    r12 = "r12"  # POLYLINE, no splines: laser and CNC software
    astm = "astm"  # ASTM D6673 / AAMA numbered layers, one BLOCK per piece, 7-bit ASCII


def parse_grain(text: str) -> tuple[float, float, float]:
    """A 3D grain direction from ``x``, ``y``, ``z`` (an axis, sign allowed) or ``X,Y,Z``.

    Raises ValueError saying what was expected.
    """
    axes = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
    word = text.strip().lower()
    sign = -1.0 if word.startswith("-") else 1.0
    if word.lstrip("+-") in axes:
        x, y, z = (sign * c + 0.0 for c in axes[word.lstrip("+-")])  # + 0.0: no negative zeros
        return (x, y, z)
    try:
        values = tuple(float(v) for v in word.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(abs(v) < float("inf") for v in values) or not any(values):
        raise ValueError(f"expected x, y, z or three numbers X,Y,Z (not all zero), got {text!r}")
    return (values[0], values[1], values[2])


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
    accept_fraction: float = 0.975  # a stripe this close to the tolerance is wide enough
    # Iso-curves sampled across a stripe to measure its deviation, and their density relative to
    # the directrices: against 33 levels at 4x, these read the maximum within 0.2% on the samples.
    deviation_levels: int = 9
    sample_density: float = 1.5
    max_stripes: int = 2000


@dataclass(frozen=True)
class PatternSettings:
    """Sizes of the marks on the cutting pattern (not user options), in millimetres."""

    notch_depth_mm: float = 3.0  # how far a notch reaches into the allowance
    notch_allowance_fraction: float = 0.6  # ... but never more than this share of the allowance
    neighbour_label_mm: float = 4.0  # height of the neighbour's id along a shared edge
    grain_fraction: float = 0.6  # the grain line spans this share of the piece across it
    seam_rel_limit: float = 5e-4  # shared edges agree within 0.1 mm or 0.05 %
    seam_abs_limit_mm: float = 0.1


@dataclass(frozen=True)
class NestSettings:
    """The nesting search (spyrrow): a fixed seed, a fixed number of threads and an evaluation budget
    make it reproducible on any machine."""

    seed: int = 7
    max_evaluations: int | None = None  # per search; None: evaluations_per_piece for each piece
    evaluations_per_piece: int = 60_000
    most_evaluations: int = 5_000_000  # per search without max_evaluations: a big job's searches stay minutes long
    starts: int = 3  # searches from seeds seed, seed + 1, ...
    refine: int = 0  # rounds of searches that start from the best layouts and only try to shorten them
    refined: int = 2  # ... from this many of the best
    parallel: int = 1  # searches run side by side; the result does not depend on it
    time_limit_s: int = 600  # a safety net only: the budget ends each search long before
    exploration_share: float = 0.5  # of the budget; the rest shortens the best layout found
    workers: int = 2  # threads of one search (a fixed count: the same result on every machine)
    simplify_mm: float = 0.5  # outlines handed to the solver are simplified this much, outward (and grown by it)

    def budget(self, pieces: int) -> int:
        """Evaluations per search for this many pieces."""
        return int(self.max_evaluations or max(1, min(self.evaluations_per_piece * pieces, self.most_evaluations)))


@dataclass(frozen=True)
class MethodSettings:
    """Numerical settings of the comparison methods elber, hoschek, gaussian (not user options)."""

    elber_flat_curvature: float = 0.05  # curvature varying less than this (relative) has no peak: midpoint
    hoschek_meridian_fraction: float = 0.05  # meridian chord error <= this * tolerance, the rest for the k-gon
    hoschek_max_residual: float = 0.1  # a surface of revolution within this * tolerance of one
    gaussian_chord_fraction: float = 0.1  # the one-piece mesh keeps its chord error <= this * tolerance
    gaussian_max_vertices: int = 12_000  # ... with at most this many vertices
    gaussian_dart_strain: float = 0.02  # darts are cut where an edge is stretched more than this
    gaussian_darts_per_round: int = 8  # darts cut at one front, at most
    gaussian_max_darts: int = 64
    gaussian_dart_spacing: int = 3  # edges between darts, at least
    gaussian_min_area: float = 0.1  # a flat triangle keeps at least this share of its 3D area


@dataclass(frozen=True)
class CheckSettings:
    """The limits of `flatten check` (flatten_cli/check.py), which re-measures what a run wrote."""

    edge_error: float = 1e-6  # a flat edge keeps its 3D length within this (relative; short edges: of the part)
    strain_slack: float = 1e-6  # --max-strain E: principal stretches within 1 +- (E + this)
    overlap_share: float = 1e-9  # two pieces overlap when they share more than this share of the flat area
    seam_reach: float = 1e-6  # an edge lies on another piece's boundary within this x the part's diagonal
    seam_abs_mm: float = 0.1  # the two sides of a seam agree within 0.1 mm + 0.05 %, as the pattern stage
    seam_relative: float = 5e-4
    dxf_match: float = 1e-6  # DXF outlines: areas (relative) and centres (x the piece's size) as in the OBJ
    area_match: float = 1e-6  # the report's areas against the pieces', relative
    report_relative: float = 0.3  # the report's max deviation within 30 % of the measured one,
    report_tolerance_share: float = 0.1  # ... or within 0.1 x the tolerance
    samples: int = 50_000  # random points on the surface and on the stripes, besides their vertices
    # then around the farthest 1 / refine_share of them, refine_points more each, within these
    # barycentric radii in turn: the peaks that uniform points miss by a little
    refine_share: int = 50
    refine_points: int = 8
    refine_radii: tuple[float, ...] = (0.3, 0.08, 0.02)
    seed: int = 1


@dataclass(frozen=True)
class Options:
    tolerance: float = 0.5
    tolerance_relative: float | None = None  # a share of the input's bounding-box diagonal (-t 0.5%)
    metric: Metric = Metric.max
    method: Method = Method.dc
    split: Split = Split.adaptive
    direction: Direction = Direction.auto
    prefer: Prefer = Prefer.pieces  # what --direction auto weighs: stripes or the roll their pieces need
    axis: Axis = Axis.auto  # meshes: the slicing axis of the cross-sections
    # closed sections are cut where the ray from their centre towards this side leaves them: +y is
    # the back of a model that faces -y (a CAD front view), where seams are hidden
    seam: Seam = Seam.plus_y
    division: Division = Division.auto  # meshes: sections along the axis, or pieces of facets
    crease_angle: float | None = 30.0  # meshes: edges whose facets' normals differ more are seams; None: off
    units: Units | None = None  # None: what the file says, else mm
    formats: tuple[str, ...] = ("dxf", "svg")
    strict: bool = False
    seam_allowance: float = 0.0
    notch_spacing: float = 50.0
    gap: float = 5.0
    sheet_width: float | None = None
    sheet_length: float | None = None
    layout: Layout = Layout.rows
    dxf_flavor: DxfFlavor = DxfFlavor.r2010
    grain: tuple[float, float, float] | None = None  # 3D grain direction; None: a ruling
    max_piece_length: float | None = None  # cut longer pieces along rulings (better nesting)
    preview: bool = False  # also NAME.preview.png (3D, deviation), NAME.pattern.png and NAME.report.html
    max_strain: float = 0.0  # elastic material: pieces stretch into shape by at most this (0: exact stripes)
    max_ease: float = 0.005  # elastic pieces: a seam's two flat lengths differ by at most this share
    cuts: tuple[str, ...] = ()  # style lines: files of curves on the surface that must be seams
    cut_distance: float = 5.0  # tolerances: a cut curve farther than this from the surface is an error
    max_memory: int | None = None  # bytes an input may use (budget.py); None: half the machine's memory
    stripes: StripeSettings = field(default_factory=StripeSettings)
    marks: PatternSettings = field(default_factory=PatternSettings)
    nest: NestSettings = field(default_factory=NestSettings)
    methods: MethodSettings = field(default_factory=MethodSettings)

    @property
    def length_units(self) -> Units:
        """The units drawn into the pattern files (mm when neither the user nor the file said)."""
        return Units(self.units) if self.units is not None else Units.mm
