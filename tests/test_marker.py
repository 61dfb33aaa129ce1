"""`flatten nest`: several runs on one marker, read back from their files: every piece placed once
per copy by a rigid motion, none overlapping, labelled with its part and id, the marker's figures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon
from typer.testing import CliRunner

from flatten_cli.check import read_dxf_loops
from flatten_cli.cli import app
from flatten_cli.marker import read_run

from .surfaces import cone_frustum, cylinder

runner = CliRunner()


@pytest.fixture(scope="module")
def job(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("job")
    np.savez(tmp / "can.npz", points=cylinder(40.0, 120.0, nu=61, nv=7), units="mm")
    np.savez(tmp / "funnel.npz", points=cone_frustum(math.radians(30), 60.0, 160.0, nu=61, nv=7), units="mm")
    result = runner.invoke(app, ["run", str(tmp / "can.npz"), str(tmp / "funnel.npz"), "-o", str(tmp / "out"),
                                 "-t", "0.5", "--seam-allowance", "4", "--max-piece-length", "150", "--quiet"])
    assert result.exit_code == 0, result.output
    return tmp


def test_two_runs_and_two_copies_on_one_marker(job: Path):
    out = job / "marker"
    result = runner.invoke(app, ["nest", str(job / "out"), "-o", str(out), "--copies", "2", "--budget", "20000",
                                 "--gap", "3"])
    assert result.exit_code == 0, result.output
    marker = json.loads((out / "marker.json").read_text())
    runs = {name: read_run(job / "out" / name) for name in ("can", "funnel")}
    expected = 2 * sum(len(r.pieces) for r in runs.values())
    assert marker["summary"]["pieces"] == len(marker["pieces"]) == expected
    assert {(p["part"], p["id"], p["copy"]) for p in marker["pieces"]} == {
        (name, piece.id, copy) for name, run in runs.items() for piece in run.pieces for copy in (1, 2)}
    loops = read_dxf_loops(out / "marker.dxf").loops
    assert len(loops["OUTLINE"]) == len(loops["CUT"]) == expected
    # each placement is the rigid motion that puts the run's outline onto one of the marker's outlines
    outlines = [Polygon(loop) for loop in loops["OUTLINE"]]
    for row in marker["pieces"]:
        piece = next(p for p in runs[row["part"]].pieces if p.id == row["id"])
        angle = math.radians(row["rotation_deg"])
        turn = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
        moved = Polygon(piece.flat[piece.outline] @ turn.T + np.array(row["position"]))
        assert max(moved.symmetric_difference(o).area for o in outlines) >= 0  # a valid polygon
        assert min(moved.symmetric_difference(o).area for o in outlines) <= 1e-6 * moved.area
    # cut lines apart by the gap, inside the roll
    cuts = [Polygon(loop) for loop in loops["CUT"]]
    for i in range(len(cuts)):
        for j in range(i + 1, len(cuts)):
            assert cuts[i].distance(cuts[j]) >= 3.0 - 1e-6
    width, length = marker["summary"]["sheet"]
    assert width == 1000.0
    assert all(c.bounds[0] >= 3.0 - 1e-6 and c.bounds[2] <= width - 3.0 + 1e-6 and c.bounds[1] >= 3.0 - 1e-6
               for c in cuts)
    assert marker["summary"]["utilisation"] == pytest.approx(sum(c.area for c in cuts) / (width * length))
    svg = (out / "marker.svg").read_text()
    assert 'width="1000mm"' in svg
    labels = [row["marker_id"] for row in marker["pieces"]]
    assert "can:S01a#2" in labels and all(label in svg for label in labels)


def test_the_same_job_nests_the_same_way_twice(job: Path):
    layouts = []
    for k in (1, 2):
        out = job / f"again{k}"
        result = runner.invoke(app, ["nest", str(job / "out" / "can"), "-o", str(out), "--budget", "20000"])
        assert result.exit_code == 0, result.output
        layouts.append([(p["rotation_deg"], p["position"]) for p in json.loads((out / "marker.json").read_text())
                        ["pieces"]])
    assert layouts[0] == layouts[1]


def test_a_folder_that_is_no_run_is_refused_in_one_line(tmp_path: Path):
    (tmp_path / "empty").mkdir()
    result = runner.invoke(app, ["nest", str(tmp_path / "empty"), "-o", str(tmp_path / "m")])
    assert result.exit_code == 3
    assert "holds no run" in result.output and "Traceback" not in result.output
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize("flavor", ["r12", "astm"])
def test_runs_written_in_other_dxf_flavours_nest_alike(job: Path, flavor: str):
    runs = job / f"out-{flavor}"
    result = runner.invoke(app, ["run", str(job / "can.npz"), "-o", str(runs), "-t", "0.5", "--seam-allowance", "4",
                                 "--dxf-flavor", flavor, "--quiet"])
    assert result.exit_code == 0, result.output
    out = job / f"marker-{flavor}"
    result = runner.invoke(app, ["nest", str(runs), "-o", str(out), "--budget", "20000", "--dxf-flavor", flavor])
    assert result.exit_code == 0, result.output
    marker = json.loads((out / "marker.json").read_text())
    run = read_run(runs / "can")
    areas = sorted(Polygon(p.edges["cut"]).area for p in run.pieces)
    assert sorted(p["cut_area"] for p in marker["pieces"]) == pytest.approx(areas, rel=1e-9)
    assert all(p.flat[p.outline].shape[0] >= 3 and len(p.edges["cut"]) >= 3 for p in run.pieces)
