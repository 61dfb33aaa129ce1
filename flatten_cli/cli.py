"""The `flatten` command: parse, call the library, print, and turn errors into exit codes.

The library knows nothing of this module; user errors become one line and exit code 3.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from . import __version__
from .batch import EXIT_BAD_INPUT, EXIT_OK, EXIT_OUT_OF_TOLERANCE, INPUT_SUFFIXES, Executor
from .options import (
    Axis,
    Direction,
    Division,
    DxfFlavor,
    Layout,
    Method,
    Metric,
    NestSettings,
    Prefer,
    Seam,
    Split,
    Units,
)

if TYPE_CHECKING:
    from .batch import BatchItem, BatchResult

EXIT_CODES_HELP = ("\b\nExit codes:\n"
                   "  0  done\n"
                   "  1  --strict and a piece outside tolerance; flatten check: a check failed\n"
                   "  2  usage error (also: the Dask scheduler cannot be reached)\n"
                   "  3  an input could not be read, is not a usable surface, or would exceed --max-memory\n"
                   "     (one line, no output for it)\n"
                   "  4  an internal error while flattening one input (a bug: its traceback is printed)")

# Plain click help: typer's rich help imports rich.markdown and pygments, 0.14 s on every --help.
app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  pretty_exceptions_enable=False, epilog=EXIT_CODES_HELP,
                  help="Flatten curved 3D surfaces into flat cutting patterns of developable stripes.")

__all__ = ["app", "main", "EXIT_OK", "EXIT_OUT_OF_TOLERANCE", "EXIT_BAD_INPUT", "INPUT_SUFFIXES"]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"flatten {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """Flatten curved 3D surfaces into flat cutting patterns of developable stripes."""


def _parsed(text: str | None, parse: Any, hint: str) -> Any:
    """parse(text), None for None; a bad value is typer's usage error naming the option."""
    if text is None:
        return None
    try:
        return parse(text)
    except ValueError as exc:  # OptionsError is a ValueError too
        raise typer.BadParameter(str(exc), param_hint=hint) from None


def _grain(text: str | None) -> tuple[float, float, float] | None:
    from .options import parse_grain

    return _parsed(text, parse_grain, "--grain")


def _tolerance(text: str) -> tuple[float, float | None]:
    """(absolute tolerance, share of the diagonal or None) from ``0.5`` or ``0.5%``."""
    word = text.strip()
    relative = word.endswith("%")
    try:
        value = float(word[:-1] if relative else word)
    except ValueError:
        value = float("nan")
    if not (value > 0 and value < float("inf")):
        raise typer.BadParameter(f"expected a positive number, or a percentage such as 0.5%, got {text!r}",
                                 param_hint="-t/--tolerance")
    return (value, None) if not relative else (value, value / 100.0)


def _crease(text: str) -> float | None:
    if text.strip().lower() in ("off", "none"):
        return None
    try:
        angle = float(text)
    except ValueError:
        angle = float("nan")
    if not 0 < angle < 180:
        raise typer.BadParameter(f"expected an angle in degrees between 0 and 180, or off, got {text!r}",
                                 param_hint="--crease-angle")
    return angle


def _memory(text: str | None) -> int | None:
    from .budget import parse_size

    return _parsed(text, parse_size, "--max-memory")


def _cut_files(paths: list[Path] | None) -> tuple[str, ...]:
    """The --cuts files as absolute paths (workers may run elsewhere)."""
    return tuple(str(p.resolve()) for p in paths or ())


def _error_line(message: str) -> None:
    typer.echo(f"error: {message}", err=True)


# Options that `run` and `compare` share.
OutOption = Annotated[Path, typer.Option("-o", "--out", help="Output folder.")]
ToleranceOption = Annotated[str, typer.Option("-t", "--tolerance",
                                              help="Allowed deviation of the stripes from the surface, input units;"
                                                   " with %, a share of the input's bounding-box diagonal"
                                                   " (0.5%).")]
MetricOption = Annotated[Metric, typer.Option(help="max: Hausdorff both ways; mean: the paper's Eq. 4.")]
UnitsOption = Annotated[Units | None, typer.Option(help="Units of the input coordinates [default: file's, else mm].")]
MethodOption = Annotated[Method, typer.Option(help="Stripe method (dc = divide and conquer).")]
SplitOption = Annotated[Split, typer.Option(help="How a stripe too wide is split: adaptive, the widest stripe within"
                                                 " tolerance; midpoint, the paper's Eq. 5.")]
DirectionOption = Annotated[Direction, typer.Option(help="Iso-curve family used as directrices (dc and elber).")]
PreferOption = Annotated[Prefer, typer.Option(
    help="What --direction auto weighs: pieces (fewer stripes) or material (less roll: the family whose pieces'"
         " convex hulls, grown by the allowance and half the gap, cover less; often more pieces).")]
AxisOption = Annotated[Axis, typer.Option(help="Meshes: slicing axis of the cross-sections (auto: longest"
                                               " principal axis).")]
DivisionOption = Annotated[Division, typer.Option(
    help="Meshes: sections along the axis (smooth bodies), field (level sets of a harmonic field: a body without"
         " branches, bent or not), facets (pieces of the simplified mesh: any mesh), or auto: the stripes that"
         " cover the body within tolerance with the fewest pieces, else facets.")]
CreaseOption = Annotated[str, typer.Option(
    help="Meshes: edges whose faces meet at more than this angle (degrees) are seams; off: none.")]
SeamOption = Annotated[Seam, typer.Option(help="Closed sections are cut open on this side (+y: the back of a"
                                               " model facing -y).")]
MaxStrainOption = Annotated[float, typer.Option(
    min=0.0, max=0.5, help="Elastic material: fewer, wider pieces of the surface itself that stretch into shape by"
                           " at most this (0.03 = 3 %); 0: exact developable stripes.")]
MaxEaseOption = Annotated[float, typer.Option(
    min=0.0, help="--max-strain: the two flat sides of a seam differ by at most this share of its length.")]
CutsOption = Annotated[list[Path] | None, typer.Option(
    "--cuts", help="Style lines: curves on the surface that must be seams (CSV curve,x,y,z; OBJ l polylines;"
                   " DXF 3D polylines, lines, splines). May be given several times.")]
CutDistanceOption = Annotated[float, typer.Option(
    min=0.0, help="--cuts: a curve farther than this many tolerances from the surface is an error.")]


@app.command(epilog=EXIT_CODES_HELP)
def run(
    paths: Annotated[list[Path], typer.Argument(help="Input files or directories (recursed).")],
    out: OutOption = Path("flat"),
    tolerance: ToleranceOption = "0.5",
    metric: MetricOption = Metric.max,
    method: MethodOption = Method.dc,
    split: SplitOption = Split.adaptive,
    direction: DirectionOption = Direction.auto,
    prefer: PreferOption = Prefer.pieces,
    axis: AxisOption = Axis.auto,
    seam: SeamOption = Seam.plus_y,
    division: DivisionOption = Division.auto,
    crease_angle: CreaseOption = "30",
    units: UnitsOption = None,
    formats: Annotated[str, typer.Option("--format", help="Pattern files to write, comma separated.")] = "dxf,svg",
    strict: Annotated[bool, typer.Option(help="Exit 1 when any stripe is outside tolerance.")] = False,
    seam_allowance: Annotated[float, typer.Option(min=0.0, help="CUT = OUTLINE offset outward by this.")] = 0.0,
    gap: Annotated[float, typer.Option(min=0.0, help="Clearance between pieces on the sheet.")] = 5.0,
    sheet_width: Annotated[float | None, typer.Option(help="Width of the material [default: 1000 or wider].")]
    = None,
    sheet_length: Annotated[float | None, typer.Option(help="Length of the sheet (leave out for a roll).")] = None,
    notch_spacing: Annotated[float, typer.Option(min=1e-9, help="Match marks along shared edges, this far apart.")]
    = 50.0,
    layout: Annotated[Layout, typer.Option(help="rows: shelves; nest: spyrrow packing, free rotations.")]
    = Layout.rows,
    dxf_flavor: Annotated[DxfFlavor, typer.Option(
        help="r2010: named layers; r12: POLYLINE for laser/CNC; astm: ASTM D6673/AAMA, a BLOCK per piece.")]
    = DxfFlavor.r2010,
    grain: Annotated[str | None, typer.Option(
        help="Grain direction on the surface: x, y, z or X,Y,Z; nest keeps it along the roll"
             " [default: a ruling, free rotation].")] = None,
    max_piece_length: Annotated[float | None, typer.Option(
        min=1e-9, help="Cut longer pieces along rulings into equal parts (nests with less waste).")] = None,
    nest_budget: Annotated[int | None, typer.Option(
        min=1, help=f"--layout nest: evaluations per search ({NestSettings.starts} seeded searches); more packs"
                    " tighter, slower"
                    f" [default: {NestSettings.evaluations_per_piece:,} per piece, at most"
                    f" {NestSettings.most_evaluations:,}].")] = None,
    quiet: Annotated[bool, typer.Option(help="No progress bar, no lines per input, no summary table.")] = False,
    jobs: Annotated[int, typer.Option("-j", "--jobs", min=1, help="Worker processes for several inputs.")] = 1,
    executor: Annotated[Executor, typer.Option(help="Where the inputs run: local processes or a Dask cluster.")]
    = Executor.local,
    scheduler: Annotated[str | None, typer.Option(
        help="With --executor dask: the scheduler's address (tcp://host:8786), or 'local' for a LocalCluster"
             " of --jobs workers.")] = None,
    skip_existing: Annotated[bool, typer.Option(
        help="Skip inputs whose file and options are unchanged since the last run into OUT"
             " (sha256 recorded in OUT/batch-report.json).")] = False,
    preview: Annotated[bool, typer.Option(
        help="Also write NAME.preview.png (3D, deviation), NAME.pattern.png and NAME.report.html.")] = False,
    max_strain: MaxStrainOption = 0.0,
    max_ease: MaxEaseOption = 0.005,
    cuts: CutsOption = None,
    cut_distance: CutDistanceOption = 5.0,
    max_memory: Annotated[str | None, typer.Option(
        help="Memory one input may use (4G, 500M); an input estimated to need more is refused before the work"
             " starts (exit 3) [default: half the machine's memory].")] = None,
) -> None:
    """Flatten each input into OUT/NAME/: DXF, SVG, report and 3D stripes."""
    from .batch import find_inputs, read_batch_report, run_batch, write_batch_report
    from .errors import SchedulerError
    from .options import Options

    wanted = tuple(f.strip().lower() for f in formats.split(",") if f.strip())
    unknown = [f for f in wanted if f not in ("dxf", "svg")]
    if unknown:
        raise typer.BadParameter(f"unknown format {unknown[0]!r}; choose from dxf, svg", param_hint="--format")
    absolute, relative = _tolerance(tolerance)
    options = Options(tolerance=absolute, metric=metric, method=method, split=split, direction=direction,
                      prefer=prefer, units=units, formats=wanted, strict=strict, seam_allowance=seam_allowance,
                      gap=gap, sheet_width=sheet_width, sheet_length=sheet_length, preview=preview)
    options = dataclasses.replace(options, notch_spacing=notch_spacing, layout=layout, dxf_flavor=dxf_flavor,
                                  grain=_grain(grain), max_piece_length=max_piece_length, axis=axis, seam=seam,
                                  nest=dataclasses.replace(options.nest, max_evaluations=nest_budget),
                                  tolerance_relative=relative, division=division, crease_angle=_crease(crease_angle),
                                  max_strain=max_strain, max_ease=max_ease,
                                  cuts=_cut_files(cuts), cut_distance=cut_distance,
                                  max_memory=_memory(max_memory))
    if scheduler is not None and executor != Executor.dask:
        executor = Executor.dask  # an address (or 'local') only makes sense for Dask
    items, problems = find_inputs(paths, out)
    for row in problems:
        _error_line(row["message"])
    show = _Show(quiet, len(items))
    stages = _Stages(len(items) == 1 and jobs == 1 and executor == Executor.local and _progress_wanted(quiet))
    try:
        with show, stages:
            result = run_batch(items, options, jobs=jobs, executor=executor, scheduler=scheduler,
                               skip_existing=skip_existing, previous=read_batch_report(out) if skip_existing else None,
                               done=lambda i, row: show.done(items[i], row))
    except SchedulerError as exc:
        _error_line(str(exc))
        raise typer.Exit(exc.exit_code) from None
    result = dataclasses.replace(result, rows=problems + result.rows)
    if len(items) + len(problems) > 1 or any(p.is_dir() for p in paths) or skip_existing:
        write_batch_report(out, result)
        show.table(result)
    raise typer.Exit(result.exit_code)


def _progress_wanted(quiet: bool) -> bool:
    """A progress bar only for a person at a terminal: not with --quiet, in CI, or into a file."""
    return not quiet and not os.environ.get("CI") and sys.stderr.isatty()


class _Stages:
    """One input at a terminal: its stages (flatten_cli/progress.py) on a rich status line, shown
    once it has run for STAGES_AFTER seconds (a quick input prints nothing more than its line)."""

    def __init__(self, wanted: bool) -> None:
        self.wanted = wanted
        self.text = "starting"
        self.status: Any = None
        self.timer: Any = None
        self.listening: Any = None

    def __enter__(self) -> _Stages:
        if self.wanted:
            import threading

            from .progress import listening

            self.listening = listening(self.update)
            self.listening.__enter__()
            self.timer = threading.Timer(STAGES_AFTER, self._start)
            self.timer.daemon = True
            self.timer.start()
        return self

    def _start(self) -> None:
        from rich.console import Console

        self.status = Console(stderr=True).status(self.text)
        self.status.start()

    def update(self, stage: str, detail: str) -> None:
        self.text = f"[bold]flatten[/] {stage}" + (f": {detail}" if detail else "")
        if self.status is not None:
            self.status.update(self.text)

    def __exit__(self, *exc: object) -> None:
        if self.timer is not None:
            self.timer.cancel()
        if self.status is not None:
            self.status.stop()
        if self.listening is not None:
            self.listening.__exit__(None, None, None)


STAGES_AFTER = 2.0  # seconds


class _Show:
    """What `run` prints: a rich progress bar on a terminal, one line per input, a summary table."""

    def __init__(self, quiet: bool, total: int) -> None:
        self.quiet, self.total = quiet, total
        self.progress: Any = None
        self.task: Any = None

    def __enter__(self) -> _Show:
        if self.total > 1 and _progress_wanted(self.quiet):
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self.progress = Progress(TextColumn("[bold]flatten"), BarColumn(), MofNCompleteColumn(),
                                     TimeElapsedColumn(), TextColumn("{task.description}"),
                                     console=Console(stderr=True), transient=True)
            self.progress.start()
            self.task = self.progress.add_task("", total=self.total)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.progress is not None:
            self.progress.stop()

    def done(self, item: BatchItem, row: dict[str, Any]) -> None:
        for warning in row.get("warnings") or []:
            typer.echo(warning, err=True)
        if row["status"] == "error":
            _error_line(row["message"])
            if row.get("traceback"):
                typer.echo(row["traceback"].rstrip(), err=True)
        elif not self.quiet:
            within = "within" if row["status"] == "ok" else "OUTSIDE"
            skipped = " (unchanged, skipped)" if row.get("skipped") else ""
            strain = row.get("max_edge_strain") or 0.0
            # a one-piece method distorts: say so next to the deviation
            stretched = f", max edge strain {strain:.3g} (not isometric)" if strain > 1e-6 else ""
            if row.get("strain_limit"):  # elastic pieces: the strain is the point, and has its limit
                stretched = f", max strain {row['max_strain']:.3g} (limit {row['strain_limit']:g})"
            uncovered = f" ({len(row['not_covered'])} part(s) of the surface not covered: see the report)" \
                if row.get("not_covered") else ""
            typer.echo(f"{item.path}: {row['stripes']} pieces, max deviation {row['max_deviation']:.4g}"
                       f" (tolerance {row['tolerance']:g}), {within} tolerance{uncovered}{stretched} -> {item.out_dir}"
                       f"{skipped}")
        if self.progress is not None:
            self.progress.update(self.task, advance=1, description=item.path.name)

    def table(self, result: BatchResult) -> None:
        """The summary table of a batch (rich; plain text when not on a terminal)."""
        if self.quiet:
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title="flatten: batch summary", title_justify="left")
        for name, justify in (("input", "left"), ("status", "left"), ("stripes", "right"),
                              ("max dev", "right"), ("seconds", "right")):
            table.add_column(name, justify=justify)  # type: ignore[arg-type]
        colour = {"ok": "green", "out_of_tolerance": "yellow", "error": "red"}
        for row in result.rows:
            status = row["status"] + (" (skipped)" if row.get("skipped") else "")
            dev = row.get("max_deviation")
            table.add_row(row["path"], f"[{colour[row['status']]}]{status}[/]", str(row.get("stripes") or "–"),
                          "–" if dev is None else f"{dev:.4g}", f"{row.get('seconds') or 0.0:.2f}")
        Console(soft_wrap=False).print(table)
        s = result.summary
        typer.echo(f"{s['inputs']} inputs: {s['ok']} ok, {s['out_of_tolerance']} out of tolerance, {s['error']} failed,"
                   f" {s['skipped']} skipped; {s['seconds']:.1f} s ({s['executor']}, {s['jobs']}"
                   f" job{'s' if s['jobs'] != 1 else ''}); exit code {s['exit_code']}")


@app.command()
def info(path: Annotated[Path, typer.Argument(help="An input file.")],
         tolerance: ToleranceOption = "0.5",
         crease_angle: CreaseOption = "30") -> None:
    """Print what was read: kind, size, units, bounding box, closed directions, curvature, and the
    division and piece estimate at the tolerance."""
    from .errors import FlattenError
    from .inspect import describe
    from .options import Options

    absolute, relative = _tolerance(tolerance)
    try:
        lines = describe(path, Options(tolerance=absolute, tolerance_relative=relative,
                                       crease_angle=_crease(crease_angle)))
    except FlattenError as exc:
        _error_line(str(exc))
        raise typer.Exit(exc.exit_code) from None
    for line in lines:
        typer.echo(line)


@app.command()
def compare(
    path: Annotated[Path, typer.Argument(help="An input grid (.npz, .npy, grid .csv, .vts).")],
    out: OutOption = Path("flat"),
    tolerance: ToleranceOption = "0.5",
    metric: MetricOption = Metric.max,
    split: SplitOption = Split.adaptive,
    direction: DirectionOption = Direction.auto,
    units: UnitsOption = None,
    quiet: Annotated[bool, typer.Option(help="No table on the terminal.")] = False,
    cuts: CutsOption = None,
    cut_distance: CutDistanceOption = 5.0,
) -> None:
    """Every method (dc, elber, hoschek, gaussian) on one input: OUT/NAME/compare.json, compare.md,
    compare.png, and each method's own pattern files in OUT/NAME/METHOD/."""
    from .compare import FIELDS, compare_file
    from .errors import FlattenError
    from .options import Options

    absolute, relative = _tolerance(tolerance)
    options = Options(tolerance=absolute, metric=metric, split=split, direction=direction, units=units,
                      tolerance_relative=relative, cuts=_cut_files(cuts), cut_distance=cut_distance)
    if not path.is_file():
        _error_line(f"{path}: no such file")
        raise typer.Exit(EXIT_BAD_INPUT)
    folder = out / path.stem
    try:
        result = compare_file(path, folder, options)
    except FlattenError as exc:
        _error_line(str(exc) if str(exc).startswith(str(path)) else f"{path}: {exc}")
        raise typer.Exit(exc.exit_code) from None
    if not quiet:
        for row in result.rows:
            if row.get("error"):
                typer.echo(f"{row['method']:>8}: not run: {row['error']}")
                continue
            figures = ", ".join(f"{f} {row[f]:.4g}" for f in FIELDS[2:])
            typer.echo(f"{row['method']:>8}: {row['pieces']} pieces, {figures}")
        typer.echo(f"-> {folder / 'compare.md'}")
    raise typer.Exit(EXIT_OK)


@app.command()
def preview(
    path: Annotated[Path, typer.Argument(help="An input file.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="The picture to write (.png).")],
    tolerance: ToleranceOption = "0.5",
    metric: MetricOption = Metric.max,
    method: MethodOption = Method.dc,
    split: SplitOption = Split.adaptive,
    direction: DirectionOption = Direction.auto,
    axis: AxisOption = Axis.auto,
    seam: SeamOption = Seam.plus_y,
    division: DivisionOption = Division.auto,
    crease_angle: CreaseOption = "30",
    units: UnitsOption = None,
    cuts: CutsOption = None,
    cut_distance: CutDistanceOption = 5.0,
) -> None:
    """Draw the stripes in 3D, coloured by their distance to the surface, into a PNG (off screen)."""
    from .errors import FlattenError
    from .options import Options
    from .pipeline import flatten_file
    from .preview import render_preview, surface_triangles

    if out.suffix.lower() != ".png":
        raise typer.BadParameter(f"{out}: the picture is written as PNG; name it *.png", param_hint="-o/--out")
    absolute, relative = _tolerance(tolerance)
    options = Options(tolerance=absolute, metric=metric, method=method, split=split, direction=direction,
                      units=units, tolerance_relative=relative)
    options = dataclasses.replace(options, axis=axis, seam=seam, division=division, crease_angle=_crease(crease_angle),
                                  cuts=_cut_files(cuts), cut_distance=cut_distance)
    try:
        result = flatten_file(path, None, options)
    except FlattenError as exc:
        _error_line(str(exc) if str(path) in str(exc) else f"{path}: {exc}")
        raise typer.Exit(exc.exit_code) from None
    render_preview(result.pattern, out, surface_triangles(result.surface))
    summary = result.pattern.report["summary"]
    typer.echo(f"{path}: {summary['stripe_count']} pieces, max deviation {summary['max_deviation']:.4g}"
               f" (tolerance {result.pattern.report['tolerance']:g}) -> {out}")


@app.command(epilog=EXIT_CODES_HELP)
def nest(
    run_dirs: Annotated[list[Path], typer.Argument(help="Run folders (OUT/NAME), or a batch's OUT with runs below.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder for marker.dxf, marker.svg, marker.json.")],
    sheet_width: Annotated[float | None, typer.Option(help="Width of the roll [default: 1000 or wider].")] = None,
    sheet_length: Annotated[float | None, typer.Option(help="Length of the sheet (leave out for a roll).")] = None,
    gap: Annotated[float, typer.Option(min=0.0, help="Clearance between pieces and to the border.")] = 5.0,
    copies: Annotated[int, typer.Option(min=1, help="Nest every piece this many times (an order of N).")] = 1,
    grain: Annotated[bool, typer.Option(
        help="Keep each piece's grain line (the runs' GRAIN layer) along the roll, either way round.")] = False,
    budget: Annotated[int | None, typer.Option(
        min=1, help=f"Evaluations per search ({NestSettings.starts} seeded searches); more packs tighter, slower"
                    f" [default: {NestSettings.evaluations_per_piece:,} per piece, at most"
                    f" {NestSettings.most_evaluations:,}].")] = None,
    dxf_flavor: Annotated[DxfFlavor, typer.Option(help="r2010, r12 or astm, as for run.")] = DxfFlavor.r2010,
    formats: Annotated[str, typer.Option("--format", help="Marker files to write, comma separated.")] = "dxf,svg",
    quiet: Annotated[bool, typer.Option(help="No summary line.")] = False,
) -> None:
    """Nest the pieces of several runs (a whole job) on one marker: OUT/marker.dxf, .svg and .json."""
    from .errors import FlattenError
    from .marker import nest_runs
    from .options import Options

    wanted = tuple(f.strip().lower() for f in formats.split(",") if f.strip())
    unknown = [f for f in wanted if f not in ("dxf", "svg")]
    if unknown:
        raise typer.BadParameter(f"unknown format {unknown[0]!r}; choose from dxf, svg", param_hint="--format")
    options = Options(gap=gap, sheet_width=sheet_width, sheet_length=sheet_length, formats=wanted,
                      dxf_flavor=dxf_flavor, grain=(0.0, 0.0, 1.0) if grain else None)
    options = dataclasses.replace(options, nest=dataclasses.replace(options.nest, max_evaluations=budget))
    try:
        result = nest_runs(run_dirs, out, options, copies)
    except FlattenError as exc:
        _error_line(str(exc))
        raise typer.Exit(exc.exit_code) from None
    if not quiet:
        s = result.summary
        typer.echo(f"{s['pieces']} pieces of {len(s['runs'])} runs on {s['sheet'][0]:.6g} x {s['sheet'][1]:.6g}"
                   f" {s['units']}, utilisation {s['utilisation']:.3f}, {s['seconds']:.1f} s -> {out / 'marker.dxf'}")
    raise typer.Exit(EXIT_OK)


@app.command()
def check(
    run_dir: Annotated[Path, typer.Argument(help="One run's output folder (OUT/NAME).")],
    surface: Annotated[Path | None, typer.Option(
        help="The input that was flattened, for the deviation [default: the report's input, when found].")] = None,
    tolerance: Annotated[float | None, typer.Option(
        "-t", "--tolerance", min=1e-9, help="Allowed deviation, input units [default: the report's tolerance].")]
    = None,
    max_strain: Annotated[float | None, typer.Option(
        min=0.0, help="Elastic material: principal stretches within 1 +- E instead of isometry (0: isometry).")]
    = None,
    samples: Annotated[int | None, typer.Option(
        min=0, help="Random points on the surface and on the stripes for the deviation, besides their vertices"
                    " [default: 100000].")] = None,
) -> None:
    """Verify what a run wrote, from its files alone: isometry, folds, outlines, overlaps, DXF and SVG,
    seams, the deviation from the surface both ways, and the report's figures. Exit 1 when a check fails."""
    from .check import check_run, summary_line
    from .errors import FlattenError

    try:
        findings = check_run(run_dir, surface=surface, tolerance=tolerance, max_strain=max_strain, samples=samples)
    except FlattenError as exc:
        _error_line(str(exc))
        raise typer.Exit(exc.exit_code) from None
    for finding in findings:
        typer.echo(finding.line)
    typer.echo(summary_line(findings))
    raise typer.Exit(EXIT_OUT_OF_TOLERANCE if any(f.failed for f in findings) else EXIT_OK)


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)
