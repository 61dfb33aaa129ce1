"""The `flatten` command: parse, call the library, print, and turn errors into exit codes.

The library knows nothing of this module; user errors become one line and exit code 3.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from . import __version__
from .options import Direction, Method, Metric, Split, Units

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Flatten curved 3D surfaces into flat cutting patterns of developable stripes.")

EXIT_OK, EXIT_OUT_OF_TOLERANCE, EXIT_BAD_INPUT = 0, 1, 3
INPUT_SUFFIXES = (".npz", ".npy", ".csv", ".vts", ".obj", ".stl", ".ply", ".vtp", ".step", ".stp")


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


def _inputs(paths: list[Path]) -> list[tuple[Path, Path]]:
    """(input file, output sub-folder) pairs; files inside a directory mirror their path below it."""
    found: list[tuple[Path, Path]] = []
    for p in paths:
        if p.is_dir():
            for f in sorted(q for q in p.rglob("*") if q.is_file() and q.suffix.lower() in INPUT_SUFFIXES):
                found.append((f, f.relative_to(p).parent / f.stem))
        else:
            found.append((p, Path(p.stem)))
    return found


def _error_line(message: str) -> None:
    typer.echo(f"error: {message}", err=True)


@app.command()
def run(
    paths: Annotated[list[Path], typer.Argument(help="Input files or directories (recursed).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Output folder.")] = Path("flat"),
    tolerance: Annotated[float, typer.Option("-t", "--tolerance", min=1e-9,
                                             help="Allowed deviation of the stripes, input units.")] = 0.5,
    metric: Annotated[Metric, typer.Option(help="max: Hausdorff both ways; mean: the paper's Eq. 4.")] = Metric.max,
    method: Annotated[Method, typer.Option(help="Stripe method (dc = divide and conquer).")] = Method.dc,
    split: Annotated[Split, typer.Option(help="adaptive: widest stripe within tolerance; midpoint: Eq. 5.")]
    = Split.adaptive,
    direction: Annotated[Direction, typer.Option(help="Iso-curve family used as directrices.")] = Direction.auto,
    units: Annotated[Units | None, typer.Option(help="Units of the input coordinates [default: file's, else mm].")]
    = None,
    formats: Annotated[str, typer.Option("--format", help="Pattern files to write, comma separated.")] = "dxf,svg",
    strict: Annotated[bool, typer.Option(help="Exit 1 when any stripe is outside tolerance.")] = False,
    seam_allowance: Annotated[float, typer.Option(min=0.0, help="CUT = OUTLINE offset outward by this.")] = 0.0,
    gap: Annotated[float, typer.Option(min=0.0, help="Clearance between pieces on the sheet.")] = 5.0,
    sheet_width: Annotated[float | None, typer.Option(help="Width of the material [default: 1000 or wider].")]
    = None,
    sheet_length: Annotated[float | None, typer.Option(help="Length of the sheet (leave out for a roll).")] = None,
    quiet: Annotated[bool, typer.Option(help="No progress output.")] = False,
) -> None:
    """Flatten each input into OUT/NAME/: DXF, SVG, report and 3D stripes."""
    from .errors import FlattenError, InputError
    from .options import Options
    from .pipeline import flatten_file

    wanted = tuple(f.strip().lower() for f in formats.split(",") if f.strip())
    unknown = [f for f in wanted if f not in ("dxf", "svg")]
    if unknown:
        raise typer.BadParameter(f"unknown format {unknown[0]!r}; choose from dxf, svg", param_hint="--format")
    if method != Method.dc:
        _error_line(f"--method {method.value} is not available in this version; use --method dc")
        raise typer.Exit(2)
    options = Options(tolerance=tolerance, metric=metric, method=method, split=split, direction=direction,
                      units=units, formats=wanted, strict=strict, seam_allowance=seam_allowance, gap=gap,
                      sheet_width=sheet_width, sheet_length=sheet_length)
    missing = [p for p in paths if not p.exists()]
    inputs = _inputs([p for p in paths if p.exists()])
    worst = EXIT_OK
    rows: list[dict[str, object]] = []
    for p in missing:
        _error_line(f"{p}: no such file or directory")
        rows.append({"path": str(p), "status": "error", "message": "no such file or directory"})
        worst = EXIT_BAD_INPUT
    for path, sub in inputs:
        try:
            result = flatten_file(path, out / sub, options)
        except FlattenError as exc:
            message = str(exc) if isinstance(exc, InputError) else f"{path}: {exc}"
            _error_line(message)
            rows.append({"path": str(path), "status": "error", "message": message})
            worst = max(worst, exc.exit_code)
            continue
        summary = result.pattern.report["summary"]
        ok = result.within_tolerance
        status = "ok" if ok else "out_of_tolerance"
        if not ok and strict:
            worst = max(worst, EXIT_OUT_OF_TOLERANCE)
        rows.append({"path": str(path), "status": status, "message": "", "stripes": summary["stripe_count"],
                     "max_deviation": summary["max_deviation"], "seconds": summary["seconds"],
                     "outputs": [str(o) for o in result.outputs]})
        if not quiet:
            typer.echo(f"{path}: {summary['stripe_count']} pieces, max deviation {summary['max_deviation']:.4g}"
                       f" (tolerance {tolerance:g}), {'within' if ok else 'OUTSIDE'} tolerance"
                       f" -> {out / sub}")
    if len(inputs) + len(missing) > 1 or any(p.is_dir() for p in paths):
        _write_batch_report(out, rows)
    raise typer.Exit(worst)


def _write_batch_report(out: Path, rows: list[dict[str, object]]) -> None:
    from .writers.atomic import atomic_write_text

    counts = {s: sum(1 for r in rows if r["status"] == s) for s in ("ok", "error", "out_of_tolerance")}
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "batch-report.json",
                      json.dumps({"inputs": rows, "summary": {"inputs": len(rows), **counts}}, indent=2))


@app.command()
def info(path: Annotated[Path, typer.Argument(help="An input file.")]) -> None:
    """Print what was read: kind, size, units, bounding box, closed directions, curvature."""
    from .errors import FlattenError
    from .inspect import describe

    try:
        lines = describe(path)
    except FlattenError as exc:
        _error_line(str(exc))
        raise typer.Exit(exc.exit_code) from None
    for line in lines:
        typer.echo(line)


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)
