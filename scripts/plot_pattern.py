"""Draw a run's flat pattern (from NAME.stripes.obj) as a PNG: outlines, rulings and labels.

usage: python scripts/plot_pattern.py RUN_DIR/NAME.stripes.obj OUT.png [--rulings]
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_flat_pieces(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """piece id -> (flat vertices (n, 2), triangles (t, 3) into them)."""
    vt, groups, current = [], {}, None
    for line in path.read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "vt":
            vt.append((float(parts[1]), float(parts[2])))
        elif parts[0] == "g":
            current = parts[1]
            groups[current] = []
        elif parts[0] == "f" and current is not None:
            groups[current].append([int(c.split("/")[1]) - 1 for c in parts[1:4]])
    flat = np.array(vt)
    return {name: (flat, np.array(tri)) for name, tri in groups.items()}


def boundary_segments(tri: np.ndarray) -> np.ndarray:
    """(k, 2) vertex pairs of the edges used by one triangle only."""
    edges = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    count = Counter(map(tuple, edges))
    return np.array([e for e, c in count.items() if c == 1])


def main() -> None:
    obj, png = Path(sys.argv[1]), Path(sys.argv[2])
    pieces = read_flat_pieces(obj)
    fig, ax = plt.subplots(figsize=(12, 8))
    for name, (flat, tri) in pieces.items():
        seg = boundary_segments(tri)
        lines = flat[seg]
        ax.plot(lines[:, :, 0].T, lines[:, :, 1].T, color="#d00000", lw=0.6)
        if "--rulings" in sys.argv:
            inner = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]]]), axis=1)
            r = flat[inner[::7]]
            ax.plot(r[:, :, 0].T, r[:, :, 1].T, color="#3060ff", lw=0.2)
        c = flat[np.unique(tri)].mean(axis=0)
        ax.text(c[0], c[1], name, fontsize=6, ha="center", va="center")
    ax.set_aspect("equal")
    ax.set_title(f"{obj.name.split('.')[0]}: {len(pieces)} developable pieces (units: mm)")
    fig.savefig(png, dpi=120, bbox_inches="tight")


if __name__ == "__main__":
    main()
