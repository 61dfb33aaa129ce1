"""The acceptance check of a run's folder, for the tests: `flatten check` (in process) always, and
the independent shared checker (../shared/tools/check_pattern.py) as a second opinion where it is
present, so a fresh clone without ../shared skips nothing for want of it.

The second opinion costs 4-9 s a run (a third of the suite's time where every test asked for it):
it is asked for by the acceptance tests of the samples, the hard-mesh corpus, the methods and the
command line (``shared=True``); FLATTEN_SHARED_CHECK=all asks for it after every check."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from flatten_cli.check import Finding, check_run

SHARED_CHECKER = Path(__file__).resolve().parents[2] / "shared" / "tools" / "check_pattern.py"

__all__ = ["SHARED_CHECKER", "Checked", "assert_check_passes"]


@dataclass(frozen=True)
class Checked:
    """What both checkers said: flatten check's findings, and the shared checker's output (None
    where it is absent)."""

    findings: list[Finding]
    shared: str | None

    def finding(self, check: str) -> list[Finding]:
        return [f for f in self.findings if f.check == check]


def assert_check_passes(folder: Path, surface: Path | None = None, tolerance: float | None = None,
                        samples: int | None = None, shared_surface: Path | None = None,
                        known: frozenset[str] = frozenset(), max_strain: float | None = None,
                        shared: bool = False) -> Checked:
    """Assert that the run in ``folder`` passes `flatten check` and, where present, the shared checker.

    surface        : the input, for flatten check (any kind the tool reads)
    shared_surface : the same for the shared checker, which reads grids only as numpy files
                     [default: surface]
    samples        : random points per side for both [default: each checker's own]
    known          : checks of flatten check whose failure is a known defect, asserted by the caller
                     (Checked.finding(name)); every other check must pass
    max_strain     : elastic pieces: principal stretches within 1 +- this instead of isometry
    shared         : the shared checker's second opinion too (always with FLATTEN_SHARED_CHECK=all)
    """
    findings = check_run(folder, surface=surface, tolerance=tolerance, samples=samples, max_strain=max_strain)
    assert not any(f.failed and f.check not in known for f in findings), "\n".join(f.line for f in findings)
    wanted = shared or os.environ.get("FLATTEN_SHARED_CHECK") == "all"
    shared_output = None
    if wanted and SHARED_CHECKER.exists():
        args = [sys.executable, str(SHARED_CHECKER), str(folder)]
        reference = shared_surface if shared_surface is not None else surface
        if reference is not None:
            args += ["--surface", str(reference)]
        if tolerance is not None:
            args += ["--tolerance", str(tolerance)]
        if samples is not None:
            args += ["--samples", str(samples)]
        if max_strain is not None:
            args += ["--max-strain", str(max_strain)]
        run = subprocess.run(args, capture_output=True, text=True, timeout=600)
        assert run.returncode == 0, run.stdout + run.stderr
        shared_output = run.stdout
    return Checked(findings, shared_output)
