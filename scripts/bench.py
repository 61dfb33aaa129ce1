"""Benchmarks: wall time, peak memory and stripe count of `flatten run`, beside libigl's LSCM
(one distorted piece) on the same grids. Prints a table and writes bench.json.

usage: python scripts/bench.py [--quick]
Each case runs in its own process and reports its own peak memory (VmHWM: see own_peak_mb).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def sphere_grid(nu: int, nv: int, radius: float = 100.0, south: float = -np.pi / 2) -> np.ndarray:
    """Latitude rows from `south` to the north pole, longitude columns closed."""
    lon = np.linspace(0, 2 * np.pi, nu)
    lat = np.linspace(south, np.pi / 2, nv)
    lo, la = np.meshgrid(lon, lat)
    return radius * np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1)


def child_lscm(path: Path) -> dict:
    """LSCM of the grid as one open sheet (pole rows left out: they are single points)."""
    import igl

    pts = np.load(path)
    pts = pts["points"] if path.suffix == ".npz" else pts
    spread = np.linalg.norm(pts - pts.mean(axis=1, keepdims=True), axis=2).max(axis=1)
    pts = pts[spread > 1e-9 * np.ptp(pts.reshape(-1, 3), axis=0).max()]
    nv, nu, _ = pts.shape
    started = time.perf_counter()
    idx = np.arange(nv * nu).reshape(nv, nu)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    faces = np.vstack([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    verts = pts.reshape(-1, 3).astype(np.float64)
    loop = igl.boundary_loop(faces)
    fixed = np.array([loop[0], loop[len(loop) // 2]], dtype=np.int64)
    uv, _ = igl.lscm(verts, faces, fixed, np.array([[0.0, 0.0], [1.0, 0.0]]))
    seconds = time.perf_counter() - started
    e = np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    l3 = np.linalg.norm(verts[e[:, 0]] - verts[e[:, 1]], axis=1)
    l2 = np.linalg.norm(uv[e[:, 0]] - uv[e[:, 1]], axis=1)
    scale = float((l2 * l3).sum() / (l2 * l2).sum())  # best uniform scale, in favour of LSCM
    strain = np.abs(scale * l2 - l3) / l3
    return {"seconds": seconds, "triangles": len(faces), "pieces": 1, "max_edge_strain": float(strain.max()),
            "p95_edge_strain": float(np.percentile(strain, 95))}


def child_flatten(path: Path, tolerance: str, check: bool = False, max_strain: float = 0.0) -> dict:
    """One run in this process; tolerance "0.5" or "0.5%"; with check, `flatten check` on its files;
    max_strain > 0: elastic pieces."""
    import flatten_cli.writers  # noqa: F401  (imports are paid once per process, as igl's is for LSCM)
    from flatten_cli.options import Options
    from flatten_cli.pipeline import flatten_file

    share = float(tolerance[:-1]) / 100 if tolerance.endswith("%") else None
    options = Options(tolerance=float(tolerance.rstrip("%")), tolerance_relative=share, max_strain=max_strain)
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        result = flatten_file(path, Path(out) / path.stem, options)
        seconds = time.perf_counter() - started
        failed: list[str] = []
        if check:
            from flatten_cli.check import check_run

            failed = [f.line for f in check_run(Path(out) / path.stem, surface=path, max_strain=max_strain or None,
                                                tolerance=result.pattern.report["tolerance"]) if f.failed]
    report = result.pattern.report
    s = report["summary"]
    triangles = report["surface"].get("division", {}).get("facets", {}).get("input_triangles", 0)
    if not triangles and path.suffix.lower() in (".ply", ".obj", ".stl", ".off"):  # (a field's or sections' run)
        from flatten_cli.readers import read_input

        triangles = len(read_input(path).faces)
    return {"seconds": seconds, "pieces": s["stripe_count"], "max_deviation": s["max_deviation"],
            "tolerance": report["tolerance"], "division": report["surface"].get("division", {}).get("method", "grid"),
            "not_covered": len(s.get("not_covered", [])), "check_failed": failed,
            "max_edge_strain": s["max_edge_strain"], "max_diagonal_strain": s["max_diagonal_strain"],
            "max_strain": s.get("max_strain", 0.0),
            "triangles": int(triangles)}


def corpus_rows(tmp: Path, million: bool) -> list[dict]:
    """The hard meshes of tests/corpus.py at their default size, at 0.5 % and 1 % of the diagonal,
    each run checked by `flatten check`; with million, the 1M-triangle branching scan at 0.5 %."""
    import pyvista as pv

    sys.path.insert(0, str(ROOT))
    from tests import corpus

    jobs = [(name, {}, share) for name in corpus.CORPUS if name != "branching_scan" for share in ("0.5%", "1%")]
    if million:
        jobs.append(("branching_scan", {"resolution": corpus.BRANCHING_SCAN_1M}, "0.5%"))
    rows = []
    for name, kwargs, share in jobs:
        v, f = corpus.CORPUS[name](**kwargs)
        path = tmp / f"{name}.ply"
        pv.PolyData(v, np.hstack([np.full((len(f), 1), 3), f]).ravel()).save(path)
        ours = run_child("flatten", str(path), share, "check")
        rows.append({"case": name, "triangles": len(f), "share": share, "flatten": ours})
        print(f"{name} {len(f)} triangles at {share}: {ours['seconds']:.1f} s, {ours['peak_mb']:.0f} MB, "
              f"{ours['pieces']} pieces ({ours['division']}), max deviation {ours['max_deviation']:.4g} of "
              f"{ours['tolerance']:.4g}, check {'passed' if not ours['check_failed'] else ours['check_failed']}",
              flush=True)
    return rows


PUBLIC_MESHES = {  # sample meshes shipped inside installed packages: real meshes none of us made
    "pyvista": ("examples", ["ant.ply", "airplane.ply", "nut.ply"]),
    "pymeshlab": ("tests/sample_meshes", ["cow.obj", "bunny.obj", "bunny10k_textured.obj", "bone.ply",
                                          "rangemaps/face000.ply"]),
}
GMSH_MESHES = ["tutorials/t13_data.stl", "examples/api/object.stl", "examples/api/terrain_stl_data.stl",
               "examples/api/aneurysm_data.stl"]


def public_meshes() -> list[Path]:
    """The package sample meshes of PUBLIC_MESHES and GMSH_MESHES that this environment has."""
    import importlib.util

    found = []
    for package, (folder, names) in PUBLIC_MESHES.items():
        spec = importlib.util.find_spec(package)
        if spec is None or spec.origin is None:
            continue
        found += [p for p in (Path(spec.origin).parent / folder / n for n in names) if p.exists()]
    gmsh_docs = Path(sys.prefix) / "share" / "doc" / "gmsh"
    found += [p for p in (gmsh_docs / n for n in GMSH_MESHES) if p.exists()]
    # any folder of meshes besides, e.g. CGAL's data set (README: "Meshes none of us made")
    extra = os.environ.get("FLATTEN_BENCH_MESHES")
    if extra:
        suffixes = (".off", ".ply", ".stl", ".obj", ".step", ".stp")
        found += sorted(p for p in Path(extra).iterdir() if p.suffix.lower() in suffixes)
    return found


def public_mesh_rows() -> list[dict]:
    """Each public mesh at 1 % and 0.5 % of its diagonal, checked by `flatten check`."""
    rows = []
    for path in public_meshes():
        for share in ("1%", "0.5%"):
            ours = run_child("flatten", str(path), share, "check")
            triangles = ours.get("triangles", 0)
            rows.append({"case": path.stem[:16], "triangles": triangles, "share": share, "flatten": ours})
            print(f"{path.name} at {share}: {ours['seconds']:.1f} s, {ours['peak_mb']:.0f} MB, "
                  f"{ours['pieces']} pieces, max deviation {ours['max_deviation']:.4g} of {ours['tolerance']:.4g}, "
                  f"check {'passed' if not ours['check_failed'] else ours['check_failed']}", flush=True)
    return rows


def rough_sphere(path: Path) -> None:
    """A sphere of radius 100 with 80 random waves 2-5 mm high and 6-16 mm long over it, 1.3M triangles:
    detail over the whole surface at a 0.5 % tolerance (about 2,700 pieces), the scale a run's per-piece
    work shows at."""
    import pyvista as pv

    sphere = pv.Icosphere(radius=100.0, nsub=8)
    p = np.asarray(sphere.points)
    n = p / np.linalg.norm(p, axis=1)[:, None]
    rng = np.random.default_rng(3)
    height = np.zeros(len(p))
    for _ in range(80):
        d = rng.normal(size=3)
        height += np.sin(rng.uniform(40, 100) * (n @ (d / np.linalg.norm(d))) + rng.uniform(0, 6.28)) / np.sqrt(80)
    sphere.points = p + n * 3.0 * height[:, None]
    sphere.save(path)


def pebble_subdivided(path: Path, levels: int = 3) -> None:
    """The closed pebble sample, each triangle split into 4**levels (1.8M triangles for 3)."""
    import pyvista as pv

    sys.path.insert(0, str(ROOT / "scripts"))
    from make_samples import pebble_mesh, write_ply

    v, f = pebble_mesh()
    m = pv.PolyData(v, np.hstack([np.full((len(f), 1), 3), f]).ravel()).subdivide(levels, "linear")
    write_ply(path, np.asarray(m.points), np.asarray(m.faces).reshape(-1, 4)[:, 1:])


def _ply_faces(path: Path) -> int:
    """The face count in a PLY header."""
    with open(path, "rb") as f:
        for line in f:
            if line.startswith(b"element face"):
                return int(line.split()[2])
    return 0


def process_times(grid: Path, out: Path, repeats: int = 5) -> dict:
    """Whole-process seconds (median of repeats, alternating): `flatten run GRID -t 0.1` against a
    Python process doing libigl's LSCM of the same grid (this script's own LSCM child), and
    `flatten --help`."""
    flatten = str(Path(sys.executable).with_name("flatten"))
    runs: dict[str, list[float]] = {"flatten": [], "lscm": [], "help": []}
    commands = {"flatten": [flatten, "run", str(grid), "-t", "0.1", "-o", str(out), "--quiet"],
                "lscm": [sys.executable, __file__, "--child", "lscm", str(grid)], "help": [flatten, "--help"]}
    for _ in range(repeats):
        for key, command in commands.items():
            started = time.perf_counter()
            subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
            runs[key].append(time.perf_counter() - started)
    return {key: float(np.median(times)) for key, times in runs.items()}


def nesting_rows(tmp: Path, quick: bool) -> list[dict]:
    """`flatten nest` at its default budget: the sample sphere's pieces (5 mm allowance, 1000 mm roll) at
    -t 1 (issue 14's 13 pieces) and at the default tolerance, and (not quick) the job of the sphere, torus
    and shoe-last samples on one marker at both, at -t 1 with its pieces cut at 200 mm
    (--max-piece-length) and at -t 1 striped for material (--prefer material: whole pieces).
    Goal (issue 14): the sphere under 20 s, the job at utilisation 0.60 or more."""
    flatten = str(Path(sys.executable).with_name("flatten"))
    samples = ROOT / "sample_surfaces"
    inputs = {"sphere": samples / "sphere.npz", "torus": samples / "torus.npz", "shoe_last": samples / "shoe_last.csv"}
    jobs = [("sphere", ["sphere"], ("-t", "1")), ("sphere", ["sphere"], ("-t", "0.5"))]
    if not quick:
        jobs += [("sphere + torus + shoe last", list(inputs), ("-t", "1")),
                 ("sphere + torus + shoe last", list(inputs), ("-t", "0.5")),
                 ("sphere + torus + shoe last", list(inputs), ("-t", "1", "--max-piece-length", "200")),
                 ("sphere + torus + shoe last", list(inputs), ("-t", "1", "--prefer", "material"))]
    runs_of = {}
    for _, _, args in jobs:
        if args in runs_of:
            continue
        runs_of[args] = tmp / f"nest-runs-{len(runs_of)}"
        names = sorted({n for _, ns, a in jobs if a == args for n in ns})
        subprocess.run([flatten, "run", *[str(inputs[n]) for n in names], "-o", str(runs_of[args]), *args,
                        "--seam-allowance", "5", "--quiet"], check=True)
    rows = []
    for k, (case, names, args) in enumerate(jobs):
        out = tmp / f"marker-{k}"
        started = time.perf_counter()
        subprocess.run([flatten, "nest", *[str(runs_of[args] / n) for n in names], "-o", str(out), "--quiet"],
                       check=True)
        seconds = time.perf_counter() - started
        summary = json.loads((out / "marker.json").read_text())["summary"]
        case = f"{case} at {' '.join(args)}"
        rows.append({"case": case, "pieces": summary["pieces"], "seconds": seconds,
                     "utilisation": summary["utilisation"], "length": summary["sheet"][1]})
        print(f"nest {case}: {summary['pieces']} pieces, {seconds:.1f} s, utilisation {summary['utilisation']:.3f}, "
              f"{summary['sheet'][1]:.0f} mm of a {summary['sheet'][0]:.0f} mm roll", flush=True)
    return rows


def step_rows(tmp: Path) -> list[dict]:
    """A mechanical STEP part of 1016 faces (tests/step_models.py: bracket(38, 4), built with OpenCASCADE):
    `flatten info` and `flatten run -t 0.05%` as whole processes, the run checked by `flatten check`. Goals
    (issue 11): info within 10 s, run within 120 s, every piece within tolerance. Skipped without cadquery-ocp."""
    try:
        import OCP  # noqa: F401
    except ImportError:
        print("STEP part: skipped (cadquery-ocp is not installed: pip install 'flatten_cli[step]')", flush=True)
        return []
    sys.path.insert(0, str(ROOT))
    from tests.step_models import bracket, face_types, write_step

    path = tmp / "bracket_1000.step"
    shape = bracket(38, 4)
    write_step(shape, str(path))
    faces = sum(face_types(shape).values())
    flatten = str(Path(sys.executable).with_name("flatten"))
    rows = []
    for command, args in (("info", [str(path)]), ("run", [str(path), "-o", str(tmp / "step-out"), "-t", "0.05%",
                                                          "--quiet"])):
        rows.append({"case": f"STEP {faces} faces: flatten {command}", **run_measured([flatten, command, *args])})
    report = json.loads((tmp / "step-out" / path.stem / f"{path.stem}.report.json").read_text())
    check = subprocess.run([flatten, "check", str(tmp / "step-out" / path.stem), "--surface", str(path), "-t",
                            str(report["tolerance"])], capture_output=True, text=True)
    rows[-1].update(pieces=report["summary"]["stripe_count"], max_deviation=report["summary"]["max_deviation"],
                    tolerance=report["tolerance"], check=check.stdout.strip().splitlines()[-1] if check.stdout else "")
    for r in rows:
        extra = (f", {r['pieces']} pieces, max deviation {r['max_deviation']:.4g} of {r['tolerance']:.4g},"
                 f" flatten check: {r['check']}") if "pieces" in r else ""
        print(f"{r['case']}: exit {r['exit']}, {r['seconds']:.1f} s, {r['peak_mb']:.0f} MB peak{extra}"
              " (goals: info 10 s, run 120 s)", flush=True)
    return rows


def own_peak_mb() -> float:
    """This process's own peak resident memory (VmHWM). Not wait4's ru_maxrss: Linux carries the
    size of the process that forked a child over its exec, so every child of this benchmark, grown
    by the meshes it generated, would report at least the benchmark's own size."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_child(*args: str) -> dict:
    started = time.perf_counter()
    proc = subprocess.Popen([sys.executable, __file__, "--child", *args], stdout=subprocess.PIPE, text=True)
    _, status, _ = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - started
    out = proc.stdout.read() if proc.stdout else ""
    if status != 0:
        raise SystemExit(f"benchmark child {args} failed")
    result = json.loads(out.strip().splitlines()[-1])
    result["process_seconds"] = wall
    return result


def run_measured(command: list[str]) -> dict:
    """A command's seconds, peak memory and exit, run by a small child of its own: a process forked
    from a small one reports its own peak in wait4 (see own_peak_mb)."""
    proc = subprocess.run([sys.executable, __file__, "--measure", *command], capture_output=True, text=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    if "--child" in sys.argv:
        kind, path = sys.argv[2], Path(sys.argv[3])
        strain = next((float(a.split("=")[1]) for a in sys.argv[5:] if a.startswith("strain=")), 0.0)
        result = child_lscm(path) if kind == "lscm" else child_flatten(path, sys.argv[4], "check" in sys.argv[5:],
                                                                       strain)
        result["peak_mb"] = own_peak_mb()
        print(json.dumps(result))
        return
    if sys.argv[1:2] == ["--measure"]:
        started = time.perf_counter()
        proc = subprocess.Popen(sys.argv[2:], stdout=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        print(json.dumps({"seconds": time.perf_counter() - started, "peak_mb": usage.ru_maxrss / 1024.0,
                          "exit": os.waitstatus_to_exitcode(status)}))
        return
    quick = "--quick" in sys.argv
    rows = []
    scans: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        cases = [("sphere 361x181 (sample)", ROOT / "sample_surfaces" / "sphere.npz")]
        grids = [("hemisphere 401x201", sphere_grid(401, 201, south=0.0))]
        if not quick:
            grids += [(f"sphere {n}x{n}", sphere_grid(n, n)) for n in (200, 500, 1000)]
        for name, grid in grids:
            path = Path(tmp) / (name.replace(" ", "_") + ".npy")
            np.save(path, grid)
            cases.append((name, path))
        for name, path in cases:
            ours = run_child("flatten", str(path), "0.1")
            peer = run_child("lscm", str(path))
            rows.append({"case": name, "tolerance": 0.1, "flatten": ours, "lscm": peer,
                         "time_ratio": ours["seconds"] / peer["seconds"]})
            print(f"{name}: done", file=sys.stderr, flush=True)
        if not quick:  # scans: the pebble sample subdivided, at 0.5 mm (target for 1M: 60 s, 4 GB)
            for levels in (1, 3):
                mesh = Path(tmp) / f"pebble_{levels}.ply"
                pebble_subdivided(mesh, levels)
                ours = run_child("flatten", str(mesh), "0.5")
                triangles = _ply_faces(mesh)
                name = f"pebble mesh {triangles / 1e6:.2f}M triangles"
                scans.append({"case": name, "triangles": triangles, "tolerance": 0.5, "flatten": ours})
                print(f"{name}: {ours['seconds']:.1f} s, {ours['process_seconds']:.1f} s process, "
                      f"{ours['peak_mb']:.0f} MB peak, {ours['pieces']} pieces, "
                      f"max deviation {ours['max_deviation']:.4f}", flush=True)
        if not quick:  # detail everywhere: thousands of pieces
            mesh = Path(tmp) / "rough_sphere.ply"
            rough_sphere(mesh)
            ours = run_child("flatten", str(mesh), "0.5%")
            name = f"rough sphere {ours['triangles'] / 1e6:.2f}M triangles"
            scans.append({"case": name, "triangles": ours["triangles"], "tolerance": ours["tolerance"],
                          "flatten": ours})
            print(f"{name} at 0.5 %: {ours['seconds']:.1f} s, {ours['process_seconds']:.1f} s process, "
                  f"{ours['peak_mb']:.0f} MB peak, {ours['pieces']} pieces, "
                  f"max deviation {ours['max_deviation']:.4f} of {ours['tolerance']:.4g}", flush=True)
        scans += corpus_rows(Path(tmp), million=not quick)
        scans += public_mesh_rows()
        elastic = []  # --max-strain 0.03: the sample sphere and the pebble scan
        for name, path, tolerance in (("sphere.npz", ROOT / "sample_surfaces" / "sphere.npz", "1"),
                                      ("pebble.ply", ROOT / "sample_surfaces" / "pebble.ply", "0.5")):
            ours = run_child("flatten", str(path), tolerance, "check", "strain=0.03")
            elastic.append({"case": f"{name} --max-strain 0.03", "tolerance": float(tolerance), "flatten": ours})
            print(f"{name} --max-strain 0.03: done", file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        hemisphere = Path(tmp) / "hemisphere.npy"
        np.save(hemisphere, sphere_grid(401, 201, south=0.0))
        start_up = process_times(hemisphere, Path(tmp) / "out")
        nests = nesting_rows(Path(tmp), quick)
        steps = step_rows(Path(tmp))
    print(f"whole process, hemisphere 401x201 at -t 0.1 (median of 5): flatten {start_up['flatten']:.2f} s,"
          f" libigl LSCM {start_up['lscm']:.2f} s, ratio {start_up['flatten'] / start_up['lscm']:.2f}"
          f" (goal 0.8); flatten --help {start_up['help']:.2f} s (goal 0.3)")
    for r in nests:
        print(f"nesting {r['case']}: {r['pieces']} pieces in {r['seconds']:.1f} s, utilisation {r['utilisation']:.3f}"
              f" (goals: the sphere under 20 s, the job 0.60)")
    header = (f"{'case':<26}{'ours s':>9}{'peak MB':>9}{'pieces':>8}{'max dev':>9}{'edge strain':>13}"
              f"{'LSCM s':>9}{'peak MB':>9}{'LSCM strain':>13}{'ours/LSCM':>11}")
    print(header)
    for r in rows:
        f, p = r["flatten"], r["lscm"]
        print(f"{r['case']:<26}{f['seconds']:>9.2f}{f['peak_mb']:>9.0f}{f['pieces']:>8d}{f['max_deviation']:>9.4f}"
              f"{f['max_edge_strain']:>13.2e}{p['seconds']:>9.2f}{p['peak_mb']:>9.0f}{p['max_edge_strain']:>13.3f}"
              f"{r['time_ratio']:>11.2f}")
    print(f"\n{'hard mesh':<16}{'triangles':>10}{'tol':>6}{'s':>7}{'peak MB':>9}{'pieces':>8}{'max dev':>9}"
          f"{'of':>8}  check")
    for r in scans:
        if "share" in r:
            f = r["flatten"]
            print(f"{r['case']:<16}{r['triangles']:>10d}{r['share']:>6}{f['seconds']:>7.1f}{f['peak_mb']:>9.0f}"
                  f"{f['pieces']:>8d}{f['max_deviation']:>9.4g}{f['tolerance']:>8.4g}  "
                  f"{'passed' if not f['check_failed'] else 'FAILED'}")
    print(f"\n{'elastic':<30}{'tol':>6}{'s':>7}{'peak MB':>9}{'pieces':>8}{'max strain':>12}{'max dev':>9}  check")
    for r in elastic:
        f = r["flatten"]
        print(f"{r['case']:<30}{r['tolerance']:>6g}{f['seconds']:>7.1f}{f['peak_mb']:>9.0f}{f['pieces']:>8d}"
              f"{f['max_strain']:>12.4f}{f['max_deviation']:>9.4g}  {'passed' if not f['check_failed'] else 'FAILED'}")
    (ROOT / "bench.json").write_text(json.dumps(rows + scans + elastic + steps + [{"case": "start-up", **start_up}],
                                                indent=2))


if __name__ == "__main__":
    main()
