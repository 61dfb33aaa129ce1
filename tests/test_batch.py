"""Batch runs: process pool and Dask give the same files as one process, broken inputs only fail
themselves, unchanged inputs are skipped by their hash, exit codes are the worst of the inputs."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

import flatten_cli.batch as batch
from flatten_cli.batch import BatchItem, BatchResult, find_inputs, input_hash, run_batch
from flatten_cli.cli import app
from flatten_cli.options import Options

from .surfaces import cone_frustum, cylinder

runner = CliRunner()


@pytest.fixture()
def parts(tmp_path: Path) -> Path:
    """A folder of three small surfaces in two levels, and one broken file."""
    folder = tmp_path / "parts"
    (folder / "sub").mkdir(parents=True)
    np.save(folder / "tube.npy", cylinder(50.0, 100.0, nu=61, nv=5))
    np.save(folder / "sub" / "cone.npy", cone_frustum(0.5, 60.0, 120.0, nu=61, nv=7))
    np.save(folder / "sub" / "tube.npy", cylinder(30.0, 60.0, nu=41, nv=4))  # same name, other folder
    (folder / "broken.npz").write_bytes(b"\x00garbage")
    return folder


def run(*args: str, formats: str = "svg") -> Any:
    return runner.invoke(app, ["run", *args, "-t", "0.5", "--format", formats])


def figures(out: Path) -> dict[str, Any]:
    """Per input: status, stripe count, max deviation and the per-stripe report, minus timings."""
    batch_report = json.loads((out / "batch-report.json").read_text())
    result = {}
    for row in batch_report["inputs"]:
        entry = {k: row[k] for k in ("status", "stripes", "max_deviation", "exit_code")}
        if row["status"] != "error":
            report = json.loads(Path(row["output_dir"], Path(row["path"]).stem + ".report.json").read_text())
            report["summary"].pop("seconds")
            entry["report"] = report
        result[row["path"]] = entry
    return result


def same_files(a: Path, b: Path) -> None:
    """The DXF, SVG and OBJ files of two runs, byte for byte."""
    names = sorted(p.relative_to(a) for p in a.rglob("*") if p.suffix in (".svg", ".obj", ".dxf"))
    assert names == sorted(p.relative_to(b) for p in b.rglob("*") if p.suffix in (".svg", ".obj", ".dxf"))
    assert len(names) == 3 * 3
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_jobs_2_gives_the_same_files_as_one_process(parts: Path, tmp_path: Path):
    one, two = tmp_path / "one", tmp_path / "two"
    r1 = run(str(parts), "-o", str(one), "--quiet", formats="dxf,svg")
    r2 = run(str(parts), "-o", str(two), "--quiet", "--jobs", "2", formats="dxf,svg")
    assert r1.exit_code == r2.exit_code == 3
    assert (two / "sub" / "tube" / "tube.svg").is_file() and (two / "tube" / "tube.svg").is_file()
    assert figures(one) == figures(two)
    same_files(one, two)
    report = json.loads((two / "batch-report.json").read_text())
    assert report["summary"] | {"seconds": 0} == {
        "inputs": 4, "ok": 3, "out_of_tolerance": 0, "error": 1, "skipped": 0,
        "stripes": report["summary"]["stripes"], "seconds": 0, "jobs": 2, "executor": "local", "exit_code": 3}
    broken = next(r for r in report["inputs"] if r["status"] == "error")
    assert "broken.npz" in broken["message"] and broken["outputs"] == [] and broken["stripes"] is None
    assert "broken.npz" in r2.stderr and "Traceback" not in r2.output


def test_dask_cluster_gives_the_same_files_as_local(parts: Path, tmp_path: Path):
    pytest.importorskip("dask.distributed")
    import logging

    from dask.distributed import LocalCluster

    local, dask = tmp_path / "local", tmp_path / "dask"
    assert run(str(parts), "-o", str(local), "--quiet", formats="dxf,svg").exit_code == 3
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster:
        result = run(str(parts), "-o", str(dask), "--quiet", "--executor", "dask",
                     "--scheduler", cluster.scheduler_address, formats="dxf,svg")
    assert result.exit_code == 3, result.output
    assert figures(local) == figures(dask)
    same_files(local, dask)
    assert json.loads((dask / "batch-report.json").read_text())["summary"]["executor"] == "dask"


def test_scheduler_local_starts_a_local_cluster(parts: Path, tmp_path: Path):
    pytest.importorskip("dask.distributed")
    items = [BatchItem(parts / "tube.npy", tmp_path / "o" / "tube"),
             BatchItem(parts / "broken.npz", tmp_path / "o" / "b")]
    result = run_batch(items, Options(formats=("svg",)), executor="dask", scheduler="local", jobs=1)
    assert [r["status"] for r in result.rows] == ["ok", "error"] and result.exit_code == 3
    assert (tmp_path / "o" / "tube" / "tube.svg").is_file() and result.summary["executor"] == "dask"


def test_unreachable_scheduler_is_a_usage_error(parts: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    pytest.importorskip("dask.distributed")
    monkeypatch.setattr(batch, "SCHEDULER_TIMEOUT", "0.5s")
    result = run(str(parts / "tube.npy"), "-o", str(tmp_path / "o"), "--executor", "dask",
                 "--scheduler", "tcp://127.0.0.1:9")
    assert result.exit_code == 2
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in result.stderr
    assert "Traceback" not in result.output


def skipped_now(out: Path, parts: Path) -> list[str]:
    rows = json.loads((out / "batch-report.json").read_text())["inputs"]
    return [Path(r["path"]).relative_to(parts).as_posix() for r in rows if r["skipped"]]


def test_skip_existing_reruns_only_what_changed(parts: Path, tmp_path: Path):
    out = tmp_path / "out"
    assert run(str(parts), "-o", str(out), "--skip-existing").exit_code == 3
    svg = out / "tube" / "tube.svg"
    first = json.loads((out / "batch-report.json").read_text())
    stamp = svg.stat().st_mtime_ns

    again = run(str(parts), "-o", str(out), "--skip-existing")
    assert again.exit_code == 3  # the broken file is tried again, and fails again
    rows = {Path(r["path"]).relative_to(parts).as_posix(): r for r in
            json.loads((out / "batch-report.json").read_text())["inputs"]}
    assert {k for k, r in rows.items() if r["skipped"]} == {"tube.npy", "sub/cone.npy", "sub/tube.npy"}
    assert svg.stat().st_mtime_ns == stamp
    before = {r["path"]: r for r in first["inputs"]}
    for row in rows.values():  # a skipped input keeps its earlier figures
        assert {k: row[k] for k in ("status", "stripes", "max_deviation", "hash", "outputs")} == \
            {k: before[row["path"]][k] for k in ("status", "stripes", "max_deviation", "hash", "outputs")}
    assert "unchanged, skipped" in again.output

    np.save(parts / "tube.npy", cylinder(55.0, 100.0, nu=61, nv=5))  # one file changes
    run(str(parts), "-o", str(out), "--skip-existing")
    assert skipped_now(out, parts) == ["sub/cone.npy", "sub/tube.npy"]

    (out / "sub" / "cone" / "cone.svg").unlink()  # a missing output means run again
    run(str(parts), "-o", str(out), "--skip-existing")
    assert skipped_now(out, parts) == ["sub/tube.npy", "tube.npy"]


def test_the_hash_covers_the_bytes_and_the_options_that_matter(tmp_path: Path):
    path = tmp_path / "a.npy"
    np.save(path, cylinder(nu=11, nv=3))
    base = input_hash(path, Options())
    assert input_hash(path, Options(strict=True)) == base  # --strict changes only the exit code
    assert input_hash(path, Options(tolerance=0.4)) != base
    assert input_hash(path, Options(preview=True)) != base
    np.save(path, cylinder(nu=11, nv=3) * 1.01)
    assert input_hash(path, Options()) != base


def test_exit_code_is_the_worst_input():
    def rows(*statuses: str) -> list[dict[str, Any]]:
        return [{"status": s, "exit_code": 3 if s == "error" else 0} for s in statuses]

    assert BatchResult(rows("ok", "ok"), 0.0).exit_code == 0
    assert BatchResult(rows("ok", "out_of_tolerance"), 0.0).exit_code == 0
    assert BatchResult(rows("ok", "out_of_tolerance"), 0.0, strict=True).exit_code == 1
    assert BatchResult(rows("out_of_tolerance", "error"), 0.0, strict=True).exit_code == 3
    assert BatchResult(rows(), 0.0).summary["inputs"] == 0


def test_inputs_mirror_their_folders_and_collisions_are_named(parts: Path, tmp_path: Path):
    out = tmp_path / "out"
    items, problems = find_inputs([parts, parts / "tube.npy"], out)
    assert [i.out_dir.relative_to(out).as_posix() for i in items] == ["broken", "sub/cone", "sub/tube", "tube"]
    assert problems == []  # the same file named twice runs once
    items, problems = find_inputs([parts / "tube.npy", parts / "sub" / "tube.npy", tmp_path / "nope.npy"], out)
    assert len(items) == 1 and len(problems) == 2
    assert "would write into" in problems[0]["message"] and "nope.npy: no such file" in problems[1]["message"]
    (tmp_path / "empty").mkdir()
    items, problems = find_inputs([tmp_path / "empty"], out)
    assert items == [] and "no input files in this directory" in problems[0]["message"]
    result = run(str(parts / "tube.npy"), str(parts / "sub" / "tube.npy"), "-o", str(out))
    assert result.exit_code == 3 and (out / "tube" / "tube.svg").is_file()
    assert len(json.loads((out / "batch-report.json").read_text())["inputs"]) == 2


def crashing_run_one(path: Path, out_dir: Path, options: Options) -> dict[str, Any]:
    """run_one, except that a file called crash.npy kills its worker process the hard way."""
    if Path(path).name == "crash.npy":
        os.kill(os.getpid(), signal.SIGKILL)
    return ORIGINAL_RUN_ONE(path, out_dir, options)


ORIGINAL_RUN_ONE = batch.run_one


@pytest.mark.skipif(os.name != "posix", reason="needs fork and signals")
def test_a_crashed_worker_fails_only_its_own_input(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    import multiprocessing

    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the patched worker function reaches the workers through fork")
    monkeypatch.setattr(batch, "run_one", crashing_run_one)
    names = ["a.npy", "crash.npy", "c.npy", "d.npy"]
    for k, name in enumerate(names):
        np.save(tmp_path / name, cylinder(20.0 + k, 40.0, nu=21, nv=3))
    items = [BatchItem(tmp_path / n, tmp_path / "out" / Path(n).stem) for n in names]
    result = run_batch(items, Options(formats=("svg",)), jobs=2)
    status = {Path(r["path"]).name: r["status"] for r in result.rows}
    assert status == {"a.npy": "ok", "crash.npy": "error", "c.npy": "ok", "d.npy": "ok"}
    assert "worker process died" in result.rows[1]["message"]
    assert result.exit_code == 3


def test_no_progress_bar_in_ci_or_when_quiet(monkeypatch: pytest.MonkeyPatch):
    from flatten_cli.cli import _progress_wanted

    monkeypatch.setattr("sys.stderr.isatty", lambda: True, raising=False)
    monkeypatch.delenv("CI", raising=False)
    assert _progress_wanted(quiet=False)
    assert not _progress_wanted(quiet=True)
    monkeypatch.setenv("CI", "true")
    assert not _progress_wanted(quiet=False)
