"""The command line: exit codes, one-line errors naming the file, no partial outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatten_cli.cli import app

from .checking import assert_check_passes
from .surfaces import cylinder, sphere

runner = CliRunner()


@pytest.fixture()
def sphere_file(tmp_path: Path) -> Path:
    pts, lon, lat = sphere(100.0, nu=181, nv=91)
    path = tmp_path / "ball.npz"
    np.savez(path, points=pts, u=lon, v=lat, units="mm")
    return path


def test_run_writes_every_contract_file(sphere_file: Path, tmp_path: Path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(sphere_file), "-o", str(out), "-t", "1.0"])
    assert result.exit_code == 0, result.output
    folder = out / "ball"
    for suffix in ("dxf", "svg", "report.json", "report.md", "stripes.obj"):
        assert (folder / f"ball.{suffix}").is_file()
    report = json.loads((folder / "ball.report.json").read_text())
    assert report["summary"]["stripe_count"] == 12
    assert report["direction"] == "v" and report["units"] == "mm"
    assert report["summary"]["within_tolerance"] is True
    assert not list(folder.glob("*.tmp*"))


def test_acceptance_check_passes(sphere_file: Path, tmp_path: Path):
    out = tmp_path / "out"
    assert runner.invoke(app, ["run", str(sphere_file), "-o", str(out), "-t", "1.0"]).exit_code == 0
    assert_check_passes(out / "ball", sphere_file, tolerance=1.0, samples=50000, shared=True)


BAD_FILES = {
    "garbage.npz": b"this is not a zip file",
    "empty.npy": b"",
    "columns.csv": b"a,b,c\n1,2,3\n",
    "nan.csv": b"i,j,x,y,z\n0,0,0,0,0\n0,1,1,0,nan\n1,0,0,1,0\n1,1,1,1,0\n",
    "holes.csv": b"i,j,x,y,z\n0,0,0,0,0\n0,1,1,0,0\n1,0,0,1,0\n",
    "shape.txt": b"1 2 3",
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_input_gives_exit_3_one_line_and_no_files(name: str, tmp_path: Path):
    path = tmp_path / name
    path.write_bytes(BAD_FILES[name])
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(path), "-o", str(out)])
    assert result.exit_code == 3
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and name in lines[0]
    assert "Traceback" not in result.output
    assert not out.exists() or not any(p.is_file() for p in out.rglob("*"))


def test_wrong_array_shape_names_the_file(tmp_path: Path):
    path = tmp_path / "flat.npy"
    np.save(path, np.zeros((10, 3)))
    result = runner.invoke(app, ["run", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 3 and "flat.npy" in result.stderr


def test_one_bad_file_does_not_stop_the_others(tmp_path: Path):
    folder = tmp_path / "parts"
    (folder / "sub").mkdir(parents=True)
    np.save(folder / "sub" / "tube.npy", cylinder(50.0, 100.0, nu=61, nv=5))
    (folder / "broken.npz").write_bytes(b"\x00garbage")
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(folder), "-o", str(out), "-t", "0.5"])
    assert result.exit_code == 3
    assert (out / "sub" / "tube" / "tube.dxf").is_file()
    batch = json.loads((out / "batch-report.json").read_text())
    status = {Path(r["path"]).name: r["status"] for r in batch["inputs"]}
    assert status == {"broken.npz": "error", "tube.npy": "ok"}


def test_missing_file_and_usage_errors(tmp_path: Path):
    result = runner.invoke(app, ["run", str(tmp_path / "nope.npz"), "-o", str(tmp_path / "o")])
    assert result.exit_code == 3 and "nope.npz" in result.stderr
    assert runner.invoke(app, ["run", "x.npz", "--metric", "median"]).exit_code == 2


def test_version_and_help():
    assert runner.invoke(app, ["--version"]).exit_code == 0
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0 and "run" in result.output
    for code in range(5):
        assert f"  {code}  " in result.output, f"exit code {code} missing from --help"
    assert "internal error" in runner.invoke(app, ["run", "--help"]).output


def test_info_describes_the_grid(sphere_file: Path):
    result = runner.invoke(app, ["info", str(sphere_file)])
    assert result.exit_code == 0
    assert "closed in u: yes" in result.output and "poles: 2" in result.output
    assert "developable: no" in result.output



def test_a_tolerance_needing_too_many_stripes_is_a_clear_error(tmp_path: Path):
    from flatten_cli.errors import OptionsError
    from flatten_cli.options import Direction, Options, StripeSettings
    from flatten_cli.pipeline import flatten_file

    ball = tmp_path / "ball.npy"
    np.save(ball, sphere(100.0, nu=91, nv=46)[0])
    options = Options(tolerance=0.5, direction=Direction.v, stripes=StripeSettings(max_stripes=3))
    with pytest.raises(OptionsError, match="needs more than 3 stripes"):
        flatten_file(ball, tmp_path / "out", options)
    assert not (tmp_path / "out").exists()


def test_a_size_that_suggests_other_units_is_warned(tmp_path: Path, sphere_file: Path):
    pts, lon, lat = sphere(0.1, nu=61, nv=31)  # a 0.35 mm ball: a model in metres read as mm
    tiny = tmp_path / "tiny.npz"
    np.savez(tiny, points=pts, u=lon, v=lat)
    result = runner.invoke(app, ["run", str(tiny), "-o", str(tmp_path / "out"), "-t", "0.5%"])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "out" / "tiny" / "tiny.report.json").read_text())
    assert len(report["warnings"]) == 1 and "--units m" in report["warnings"][0]
    assert "--units m would make it 346.4 mm" in result.output
    assert "--units" in runner.invoke(app, ["info", str(tiny)]).output
    fine = runner.invoke(app, ["run", str(sphere_file), "-o", str(tmp_path / "out"), "-t", "1"])
    assert "warning" not in fine.output
    assert json.loads((tmp_path / "out" / "ball" / "ball.report.json").read_text())["warnings"] == []


def test_a_run_reports_its_stages(sphere_file: Path, tmp_path: Path):
    """The stages a terminal shows for a long input, in order (nothing listens otherwise)."""
    from flatten_cli import progress
    from flatten_cli.options import Options
    from flatten_cli.pipeline import flatten_file

    heard: list[tuple[str, str]] = []
    with progress.listening(lambda stage, detail: heard.append((stage, detail))):
        flatten_file(sphere_file, tmp_path / "out", Options(tolerance=1.0))
    stages = [stage for stage, _ in heard]
    assert stages[0] == "reading" and stages[-1] == "writing"
    assert stages.count("stripes") >= 12 and "laying out" in stages and "cutting lines" in stages
    assert heard[stages.index("stripes")][1].endswith("% of the surface")
    heard.clear()
    flatten_file(sphere_file, tmp_path / "again", Options(tolerance=1.0))
    assert heard == []
