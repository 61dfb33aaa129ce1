"""The memory budget (--max-memory): sizes read as a user writes them, an input estimated to need
more refused up front (exit 3, one line, nothing written), the default half the machine's memory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatten_cli.budget import default_budget, estimate_input, machine_memory, parse_size
from flatten_cli.cli import app
from flatten_cli.errors import OptionsError
from flatten_cli.readers import read_input

from .surfaces import sphere

runner = CliRunner()


@pytest.mark.parametrize("text,size", [("4G", 4 * 2**30), ("500M", 500 * 2**20), ("2.5GB", int(2.5 * 2**30)),
                                        ("1536MiB", 1536 * 2**20), ("3000000", 3_000_000)])
def test_sizes(text: str, size: int):
    assert parse_size(text) == size


@pytest.mark.parametrize("text", ["2x", "", "-1G", "100"])
def test_bad_sizes(text: str):
    with pytest.raises(OptionsError):
        parse_size(text)


def test_the_default_is_half_the_machine():
    assert 0 < default_budget() <= machine_memory() // 2 + 1


def test_an_input_over_the_budget_is_refused_before_the_work(tmp_path: Path):
    pts, lon, lat = sphere(100.0, nu=361, nv=181)
    path = tmp_path / "ball.npz"
    np.savez(path, points=pts, u=lon, v=lat, units="mm")
    need, what = estimate_input(read_input(path))
    assert "181 x 361" in what and need > 100 * 2**20
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(path), "-o", str(out), "--max-memory", "100M"])
    assert result.exit_code == 3
    line = result.output.strip().splitlines()[-1]
    assert "ball.npz" in line and "--max-memory" in line and "Traceback" not in result.output
    assert not (out / "ball").exists()
    result = runner.invoke(app, ["run", str(path), "-o", str(out), "-t", "1", "--max-memory", "2G", "--quiet"])
    assert result.exit_code == 0, result.output
