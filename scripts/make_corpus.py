"""Write the hard test meshes of tests/corpus.py as binary PLY files and print their facts.

    .venv/bin/python scripts/make_corpus.py [OUT_DIR] [--small] [--million] [--png PNG_DIR] [--only NAME ...]

OUT_DIR defaults to corpus-out/. One line per mesh: name, triangles, vertices, bounding box diagonal (mm),
boundary loops, genus (Euler characteristic), edge-manifold, consistently oriented, signed volume and the
generation time. --small writes the fast test versions (tests.corpus.SMALL), --million makes branching_scan
the million-triangle benchmark (tests.corpus.BRANCHING_SCAN_1M), --png also saves an off-screen render of
each mesh as PNG_DIR/NAME.png. The files are the same bytes on every run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def screenshot(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """An off-screen render of the mesh, edges off, from an oblique view."""
    import pyvista as pv

    mesh = pv.PolyData(vertices, np.hstack([np.full((len(faces), 1), 3), faces]).ravel())
    plotter = pv.Plotter(off_screen=True, window_size=(900, 700))
    plotter.add_mesh(mesh, color="#d9c7a6", smooth_shading=False, specular=0.3)
    plotter.view_isometric()
    plotter.camera.elevation = 10
    plotter.screenshot(str(path))
    plotter.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default="corpus-out", help="output folder (default corpus-out/)")
    parser.add_argument("--small", action="store_true", help="the fast test versions (tests.corpus.SMALL)")
    parser.add_argument("--million", action="store_true", help="branching_scan with about 1M triangles")
    parser.add_argument("--png", type=Path, help="also save a render of each mesh as PNG/NAME.png")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="just these meshes")
    args = parser.parse_args(argv)

    sys.path.insert(0, str(ROOT))
    from make_samples import write_ply  # scripts/ is on the path of a script run from it

    from tests.corpus import BRANCHING_SCAN_1M, CORPUS, SMALL, mesh_facts

    names = args.only or list(CORPUS)
    unknown = sorted(set(names) - set(CORPUS))
    if unknown:
        parser.error(f"unknown mesh {', '.join(unknown)}; the corpus: {', '.join(CORPUS)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.png:
        args.png.mkdir(parents=True, exist_ok=True)
    print(f"{'name':15s} {'triangles':>9s} {'vertices':>9s} {'diag mm':>8s} {'loops':>5s} {'genus':>5s} {'euler':>5s} "
          f"{'manifold':>8s} {'oriented':>8s} {'volume mm3':>11s} {'seconds':>7s}")
    for name in names:
        kwargs = dict(SMALL[name]) if args.small else {}
        if name == "branching_scan" and args.million:
            kwargs["resolution"] = BRANCHING_SCAN_1M
        started = time.perf_counter()
        v, f = CORPUS[name](**kwargs)
        seconds = time.perf_counter() - started
        facts = mesh_facts(v, f)
        write_ply(out / f"{name}.ply", v, f, double=True)
        if args.png:
            screenshot(args.png / f"{name}.png", v, f)
        manifold = facts["edge_manifold"] and facts["vertex_manifold"]
        print(f"{name:15s} {facts['triangles']:9d} {facts['vertices']:9d} {facts['bbox_diagonal']:8.1f} "
              f"{facts['boundary_loops']:5d} {facts['genus']:5d} {facts['euler']:5d} {str(manifold):>8s} "
              f"{str(facts['oriented']):>8s} {facts['signed_volume']:11.0f} {seconds:7.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
