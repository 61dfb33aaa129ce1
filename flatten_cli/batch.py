"""Many inputs in one run: finding them, running them here or on a cluster, and OUT/batch-report.json.

The library side of `flatten run`. Every input runs through `run_one`, which never raises: a
file that cannot be read becomes a row with status "error", so one broken file never stops the
others. The rows come back to the caller the same way whichever executor ran them:

- in this process, one after the other (``jobs=1``);
- in a local process pool (``jobs>1``, concurrent.futures);
- on a Dask distributed cluster (``executor="dask"``), a LocalCluster or a scheduler's address.

A worker process that dies (a crash in a native library on a damaged file) breaks a process
pool; the inputs that were in flight then run again one at a time, so only the culprit fails.

This module imports only the standard library at import time: the pipeline (numpy, scipy,
VTK) loads in whichever process runs an input, and dask.distributed only when asked for.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

from . import __version__
from .errors import FlattenError, InputError, SchedulerError
from .options import Options

__all__ = [
    "EXIT_OK",
    "EXIT_OUT_OF_TOLERANCE",
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "INPUT_SUFFIXES",
    "BATCH_REPORT",
    "Executor",
    "BatchItem",
    "BatchResult",
    "find_inputs",
    "input_hash",
    "run_one",
    "run_batch",
    "read_batch_report",
    "write_batch_report",
]

EXIT_OK, EXIT_OUT_OF_TOLERANCE, EXIT_BAD_INPUT = 0, 1, 3
EXIT_INTERNAL = 4  # a bug while running one input (its traceback is printed); never a user error
INPUT_SUFFIXES = (".npz", ".npy", ".csv", ".vts", ".obj", ".off", ".stl", ".ply", ".vtp", ".step", ".stp")
BATCH_REPORT = "batch-report.json"
STATUSES = ("ok", "out_of_tolerance", "error")
SCHEDULER_TIMEOUT = "10s"  # how long to keep trying to reach a Dask scheduler


class Executor(str, Enum):
    local = "local"
    dask = "dask"


@dataclass(frozen=True)
class BatchItem:
    """One input and the folder its files go to (OUT/NAME, or OUT/a/b/NAME below a directory)."""

    path: Path
    out_dir: Path


@dataclass
class BatchResult:
    """The rows of a run, in input order, and what they add up to."""

    rows: list[dict[str, Any]]
    seconds: float
    jobs: int = 1
    executor: str = "local"
    strict: bool = False

    @property
    def summary(self) -> dict[str, Any]:
        counts = {s: sum(1 for r in self.rows if r["status"] == s) for s in STATUSES}
        return {
            "inputs": len(self.rows), **counts,
            "skipped": sum(1 for r in self.rows if r.get("skipped")),
            "stripes": sum(int(r.get("stripes") or 0) for r in self.rows),
            "seconds": self.seconds, "jobs": self.jobs, "executor": self.executor,
            "exit_code": self.exit_code,
        }

    @property
    def exit_code(self) -> int:
        """The worst of the inputs: 3 (or 4) for a failed input, 1 for out of tolerance with strict."""
        worst = EXIT_OK
        for row in self.rows:
            if row["status"] == "error":
                worst = max(worst, int(row.get("exit_code") or EXIT_BAD_INPUT))
            elif row["status"] == "out_of_tolerance" and self.strict:
                worst = max(worst, EXIT_OUT_OF_TOLERANCE)
        return worst


# ---- finding inputs -------------------------------------------------------------------------


def find_inputs(paths: Iterable[Path], out: Path) -> tuple[list[BatchItem], list[dict[str, Any]]]:
    """The inputs named by ``paths`` (files, or directories recursed for known suffixes), and
    error rows for paths that do not exist, directories without inputs, and files that would
    write into another input's folder.

    A file found inside a directory writes to OUT/<its path below the directory>/NAME, so equal
    names in different folders never collide; a file named directly writes to OUT/NAME.
    """
    items: list[BatchItem] = []
    problems: list[dict[str, Any]] = []
    owners: dict[Path, Path] = {}
    for p in paths:
        p = Path(p)
        if p.is_dir():
            from .cuts.curves import is_curve_file

            # style lines (--cuts files) kept beside their surfaces are no input of their own
            found = sorted(q for q in p.rglob("*") if q.is_file() and q.suffix.lower() in INPUT_SUFFIXES
                           and not is_curve_file(q))
            if not found:  # most likely the wrong folder: say so rather than succeed on nothing
                problems.append(error_row(p, f"{p}: no input files in this directory (looked for"
                                             f" {', '.join(INPUT_SUFFIXES)})", EXIT_BAD_INPUT))
            pairs = [(f, out / f.relative_to(p).parent / f.stem) for f in found]
        elif p.exists():
            pairs = [(p, out / p.stem)]
        else:
            problems.append(error_row(p, f"{p}: no such file or directory", EXIT_BAD_INPUT))
            continue
        for f, folder in pairs:
            owner = owners.get(folder)
            if owner is None:
                owners[folder] = f
                items.append(BatchItem(f, folder))
            elif owner.resolve() != f.resolve():
                problems.append(error_row(
                    f, f"{f}: would write into {folder}, the folder of {owner}; "
                       "give one of them alone, or their directory", EXIT_BAD_INPUT))
            # the same file named twice runs once
    return items, problems


# ---- one input ------------------------------------------------------------------------------


def _empty_row(path: Path | str) -> dict[str, Any]:
    return {"path": str(path), "status": "error", "message": "", "stripes": None, "max_deviation": None,
            "tolerance": None, "seconds": 0.0, "outputs": [], "output_dir": None, "hash": None,
            "skipped": False}


def error_row(path: Path | str, message: str, exit_code: int, seconds: float = 0.0) -> dict[str, Any]:
    return {**_empty_row(path), "message": message, "seconds": seconds, "exit_code": exit_code}


def run_one(path: Path, out_dir: Path, options: Options) -> dict[str, Any]:
    """Flatten one input into ``out_dir`` and describe the result as a batch-report row.

    Never raises for a bad input: a FlattenError becomes status "error" with its one-line
    message; any other exception is a bug and keeps its traceback in the row.
    """
    started = time.perf_counter()
    try:
        from .pipeline import flatten_file

        result = flatten_file(path, out_dir, options)
    except FlattenError as exc:
        message = str(exc) if isinstance(exc, InputError) else f"{path}: {exc}"
        return error_row(path, message, exc.exit_code, time.perf_counter() - started)
    except Exception as exc:  # noqa: BLE001 - a bug in one input must not stop the others
        row = error_row(path, f"{path}: internal error: {type(exc).__name__}: {exc}", EXIT_INTERNAL,
                        time.perf_counter() - started)
        row["traceback"] = traceback.format_exc()
        return row
    summary = result.pattern.report["summary"]
    return {
        **_empty_row(path),
        "status": "ok" if result.within_tolerance else "out_of_tolerance",
        "stripes": summary["stripe_count"], "max_deviation": summary["max_deviation"],
        **({"not_covered": summary["not_covered"]} if summary.get("not_covered") else {}),
        "max_edge_strain": summary.get("max_edge_strain"),
        **({"max_strain": summary["max_strain"], "strain_limit": summary["strain_limit"]}
           if summary.get("strain_limit") else {}),
        **({"warnings": result.pattern.report["warnings"]} if result.pattern.report.get("warnings") else {}),
        "tolerance": result.pattern.report["tolerance"], "seconds": summary["seconds"],
        "outputs": [str(o) for o in result.outputs], "output_dir": str(out_dir), "exit_code": EXIT_OK,
    }


# ---- skipping what has not changed ----------------------------------------------------------


def _options_key(options: Options) -> dict[str, Any]:
    """The options that change the output files (--strict only changes the exit code)."""
    def plain(value: Any) -> Any:
        if isinstance(value, Enum):
            return value.value
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [plain(v) for v in value]
        return value

    values = plain(dataclasses.asdict(options))
    values.pop("strict", None)
    return values


def input_hash(path: Path, options: Options) -> str:
    """sha256 of the file's bytes, its cut files' bytes, the options that matter and the tool's version."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    for cuts in options.cuts:  # style lines: their contents matter, not only their names
        digest.update(b"\0")
        try:
            digest.update(Path(cuts).read_bytes())
        except OSError:
            digest.update(b"missing")
    digest.update(b"\0")
    digest.update(json.dumps({"options": _options_key(options), "version": __version__},
                             sort_keys=True).encode())
    return "sha256:" + digest.hexdigest()


def read_batch_report(out: Path) -> dict[str, Any] | None:
    """The batch report of an earlier run into ``out``, or None when there is none or it is unreadable."""
    try:
        report = json.loads((Path(out) / BATCH_REPORT).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return report if isinstance(report, dict) and isinstance(report.get("inputs"), list) else None


def _reusable(previous: dict[str, Any] | None) -> dict[str, dict[str, Any]]:
    """Rows of an earlier report whose outputs can be reused: path -> row."""
    rows: dict[str, dict[str, Any]] = {}
    for row in (previous or {}).get("inputs", []):
        if not isinstance(row, dict) or row.get("status") not in ("ok", "out_of_tolerance") or not row.get("hash"):
            continue
        outputs = row.get("outputs") or []
        if outputs and all(Path(str(o)).is_file() for o in outputs):
            rows[str(row.get("path"))] = row
    return rows


# ---- executors ------------------------------------------------------------------------------

Done = Callable[[int, dict[str, Any]], None]


def _run_here(items: Sequence[BatchItem], options: Options) -> Iterator[tuple[int, dict[str, Any]]]:
    for i, item in enumerate(items):
        yield i, run_one(item.path, item.out_dir, options)


def _run_pool(items: Sequence[BatchItem], options: Options, jobs: int) -> Iterator[tuple[int, dict[str, Any]]]:
    """A process pool of ``jobs`` workers; rows as they finish.

    No more inputs are handed to the pool than it has workers, so when a worker dies only the
    inputs actually running are suspects; each of them runs again alone, the rest carry on.
    """
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    from . import pipeline, writers  # noqa: F401 - loaded once here, so forked workers start warm

    def size(i: int) -> int:
        try:
            return items[i].path.stat().st_size
        except OSError:
            return 0

    # largest files first (longest-processing-time order): the last input to finish is a small one
    pending: deque[int] = deque(sorted(range(len(items)), key=lambda i: -size(i)))
    suspects: deque[int] = deque()
    while pending or suspects:
        alone = bool(suspects)
        queue = deque([suspects.popleft()]) if alone else pending
        workers = 1 if alone else min(jobs, len(queue))
        with ProcessPoolExecutor(max_workers=workers) as pool:
            running: dict[Future[dict[str, Any]], int] = {}
            try:
                while queue or running:
                    while queue and len(running) < workers:
                        i = queue.popleft()
                        running[pool.submit(run_one, items[i].path, items[i].out_dir, options)] = i
                    finished, _ = wait(running, return_when=FIRST_COMPLETED)
                    broken = False
                    for future in finished:
                        i = running.pop(future)
                        try:
                            row = future.result()
                        except BrokenProcessPool:
                            broken = True
                            if alone:
                                yield i, error_row(items[i].path, f"{items[i].path}: the worker process died "
                                                   "while flattening it (a crash in a native library?)",
                                                   EXIT_BAD_INPUT)
                            else:
                                suspects.append(i)
                            continue
                        yield i, row
                    if broken:
                        suspects.extend(running.values())  # the pool is gone: they ran with the culprit
                        running.clear()
                        break
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
        suspects = deque(sorted(suspects))


def _dask_client(scheduler: str | None, jobs: int) -> Any:
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise SchedulerError("--executor dask needs dask.distributed: pip install 'flatten_cli[dask]'") from exc
    import logging

    if scheduler in (None, "", "local"):
        cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
        return Client(cluster)
    try:
        return Client(scheduler, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SchedulerError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from exc


def _run_dask(items: Sequence[BatchItem], options: Options, jobs: int,
              scheduler: str | None) -> Iterator[tuple[int, dict[str, Any]]]:
    """Each input as one task on a Dask cluster; rows as they finish.

    The workers read the inputs and write the outputs themselves, so on a real cluster every
    worker must see the same paths (a shared file system, absolute paths).
    """
    from dask.distributed import as_completed

    client = _dask_client(scheduler, jobs)
    try:
        futures = {client.submit(run_one, item.path, item.out_dir, options, pure=False): i
                   for i, item in enumerate(items)}
        for future in as_completed(list(futures)):
            i = futures[future]
            try:
                row = future.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker fails this input, not the batch
                row = error_row(items[i].path, f"{items[i].path}: the Dask task failed: {type(exc).__name__}: {exc}",
                                EXIT_INTERNAL)
            yield i, row
    finally:
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None:
            cluster.close()


def run_batch(items: Sequence[BatchItem], options: Options, *, jobs: int = 1,
              executor: Executor | str = Executor.local, scheduler: str | None = None,
              skip_existing: bool = False, previous: dict[str, Any] | None = None,
              done: Done | None = None) -> BatchResult:
    """Run every item and return their rows in input order.

    skip_existing: an item whose hash equals the one in ``previous`` (an earlier batch report of
    the same folder) and whose outputs are all there is not run again; its earlier row comes back
    with ``"skipped": true``. done(index, row) is called in this process as each item finishes.
    """
    started = time.perf_counter()
    executor = Executor(executor)
    rows: list[dict[str, Any] | None] = [None] * len(items)
    hashes: list[str | None] = [None] * len(items)
    reusable = _reusable(previous) if skip_existing else {}
    todo: list[int] = []
    for i, item in enumerate(items):
        try:
            hashes[i] = input_hash(item.path, options)
        except OSError as exc:
            row = error_row(item.path, f"{item.path}: cannot read the file: {exc.strerror or exc}", EXIT_BAD_INPUT)
            rows[i] = row
            if done:
                done(i, row)
            continue
        earlier = reusable.get(str(item.path))
        if earlier is not None and earlier.get("hash") == hashes[i]:
            row = {**_empty_row(item.path), **earlier, "skipped": True, "exit_code": EXIT_OK}
            rows[i] = row
            if done:
                done(i, row)
        else:
            todo.append(i)
    run_items = [items[i] for i in todo]
    if not run_items:
        stream: Iterator[tuple[int, dict[str, Any]]] = iter(())
    elif executor == Executor.dask:
        stream = _run_dask(run_items, options, jobs, scheduler)
    elif jobs > 1 and len(run_items) > 1:
        stream = _run_pool(run_items, options, jobs)
    else:
        stream = _run_here(run_items, options)
    for k, row in stream:
        i = todo[k]
        row["hash"] = hashes[i]
        rows[i] = row
        if done:
            done(i, row)
    final = [r for r in rows if r is not None]
    return BatchResult(final, time.perf_counter() - started, jobs=jobs, executor=executor.value,
                       strict=options.strict)


def write_batch_report(out: Path, result: BatchResult) -> Path:
    """OUT/batch-report.json: every input with its status, figures, hash and outputs; the summary."""
    from .writers.atomic import atomic_write_text
    from .writers.report import to_json_value

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [{k: v for k, v in row.items() if k != "traceback"} for row in result.rows]
    report = to_json_value({"inputs": rows, "summary": result.summary})  # numpy scalars, NaN -> null
    path = out / BATCH_REPORT
    atomic_write_text(path, json.dumps(report, indent=2, allow_nan=False) + "\n")
    return path
