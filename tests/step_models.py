"""Mechanical STEP parts built with OpenCASCADE itself (cadquery-ocp), for the STEP reader's tests
and measurements: a plate with filleted bosses, filleted holes, slots with round ends, a lofted
(B-spline) rib and an extruded spline wall. ``bracket(columns)`` scales the face count: about 60
faces at columns=1, about 1000 at columns=38.

    python -m tests.step_models OUT.step [COLUMNS [ROWS] | boss]
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["bracket", "boss_plate", "write_step", "face_types"]


def _compound(shapes):
    from OCP.BRep import BRep_Builder
    from OCP.TopoDS import TopoDS_Compound

    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    for s in shapes:
        builder.Add(comp, s)
    return comp


def _edges(shape):
    from OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as ShapeMap
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS

    edges = ShapeMap()
    TopExp.MapShapes_s(shape, TopAbs_EDGE, edges)
    for k in range(1, edges.Extent() + 1):
        yield TopoDS.Edge(edges.FindKey(k))


def _circle_edges_at(shape, z: float, radius: float, eps: float = 1e-6):
    """The circular edges of shape lying in the plane at height z with the given radius."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GeomAbs import GeomAbs_Circle

    for e in _edges(shape):
        c = BRepAdaptor_Curve(e)
        if c.GetType() == GeomAbs_Circle:
            circ = c.Circle()
            if abs(circ.Radius() - radius) < eps and abs(circ.Location().Z() - z) < eps:
                yield e


def _line_edges_along_z(shape, eps: float = 1e-6):
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GeomAbs import GeomAbs_Line

    for e in _edges(shape):
        c = BRepAdaptor_Curve(e)
        if c.GetType() == GeomAbs_Line:
            d = c.Line().Direction()
            if abs(abs(d.Z()) - 1) < eps:
                yield e


def bracket(columns: int = 1, rows: int = 2, pitch: float = 26.0, thickness: float = 12.0):
    """A TopoDS_Shape: a plate (columns * pitch + 80) x (rows * 40 + 20) x thickness mm with
    rows x columns filleted bosses (hole through each), holes between them, slots, a lofted rib
    and a wavy rail (an extruded spline) fused along the back."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut, BRepAlgoAPI_Fuse
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakeWire
    from OCP.BRepFilletAPI import BRepFilletAPI_MakeFillet
    from OCP.BRepOffsetAPI import BRepOffsetAPI_ThruSections
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder, BRepPrimAPI_MakePrism
    from OCP.collections import Array1_gp_Pnt as TColgp_Array1OfPnt
    from OCP.GC import GC_MakeCircle
    from OCP.GeomAPI import GeomAPI_PointsToBSpline
    from OCP.gp import gp_Ax2, gp_Circ, gp_Dir, gp_Pnt, gp_Vec

    length = columns * pitch + 80.0
    width = rows * 40.0 + 20.0
    plate = BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), length, width, thickness).Shape()
    # rounded vertical corners: 4 cylinders
    fil = BRepFilletAPI_MakeFillet(plate)
    for e in _line_edges_along_z(plate):
        fil.Add(6.0, e)
    plate = fil.Shape()
    boss_r, boss_h, hole_r = 9.0, 8.0, 4.0
    centres = [(60.0 + i * pitch, 20.0 + j * 40.0) for i in range(columns) for j in range(rows)]
    bosses = [BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, y, thickness - 1.0), gp_Dir(0, 0, 1)), boss_r,
                                       boss_h + 1.0).Shape() for x, y in centres]
    fuse = BRepAlgoAPI_Fuse(plate, _compound(bosses))
    fuse.SimplifyResult()
    body = fuse.Shape()
    # fillets: boss bases (tori) and boss tops (tori)
    fil = BRepFilletAPI_MakeFillet(body)
    for e in _circle_edges_at(body, thickness, boss_r):
        fil.Add(2.5, e)
    for e in _circle_edges_at(body, thickness + boss_h, boss_r):
        fil.Add(1.5, e)
    body = fil.Shape()
    # through holes: one in each boss, one between neighbouring bosses of a row
    holes = [BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, y, -1.0), gp_Dir(0, 0, 1)), hole_r,
                                      thickness + boss_h + 2.0).Shape() for x, y in centres]
    holes += [BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(60.0 + (i + 0.5) * pitch, 20.0 + j * 40.0 + 20.0, -1.0),
                                              gp_Dir(0, 0, 1)), 3.5, thickness + 2.0).Shape()
              for i in range(columns - 1) for j in range(rows - 1)]
    # slots with round ends near the ends of the plate
    slots = []
    for x0 in (12.0, length - 28.0):
        for y0 in (width * 0.3, width * 0.6):
            slots.append(BRepPrimAPI_MakeBox(gp_Pnt(x0, y0 - 3.0, -1.0), 16.0, 6.0, thickness + 2.0).Shape())
            for xc in (x0, x0 + 16.0):
                slots.append(BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(xc, y0, -1.0), gp_Dir(0, 0, 1)), 3.0,
                                                      thickness + 2.0).Shape())
    slot_tool = BRepAlgoAPI_Fuse(slots[0], _compound(slots[1:])).Shape()
    cut = BRepAlgoAPI_Cut(body, _compound([*holes, slot_tool]))
    cut.SimplifyResult()
    body = cut.Shape()
    # fillet the top rims of the holes between bosses (tori)
    fil = BRepFilletAPI_MakeFillet(body)
    added = 0
    for e in _circle_edges_at(body, thickness, 3.5):
        fil.Add(1.0, e)
        added += 1
    if added:
        body = fil.Shape()
    # a lofted rib (B-spline faces) along the underside
    sections = []
    # (in the corridor between a row of bosses and the holes between them: no feature grazes another)
    rib_y = 30.0 + 40.0 * ((rows - 1) // 2)
    for x, r in ((length * 0.25, 3.0), (length * 0.5, 4.2), (length * 0.75, 2.5)):
        circ = gp_Circ(gp_Ax2(gp_Pnt(x, rib_y, 0.0), gp_Dir(1, 0, 0)), r)
        edge = BRepBuilderAPI_MakeEdge(GC_MakeCircle(circ).Value()).Edge()
        sections.append(BRepBuilderAPI_MakeWire(edge).Wire())
    loft = BRepOffsetAPI_ThruSections(True, False)
    for w in sections:
        loft.AddWire(w)
    loft.Build()
    ribs = [loft.Shape()]
    # more lofted knobs under the plate, one every ten columns (B-spline faces)
    for i in range(0, columns, 10):
        x = 60.0 + i * pitch + pitch / 2
        knob = BRepOffsetAPI_ThruSections(True, False)
        for z, r in ((0.5, 7.0), (-6.0, 5.0), (-10.0, 2.5)):
            circ = gp_Circ(gp_Ax2(gp_Pnt(x, width * 0.2, z), gp_Dir(0, 0, 1)), r)
            knob.AddWire(BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(GC_MakeCircle(circ).Value()).Edge()).Wire())
        knob.Build()
        ribs.append(knob.Shape())
    body = BRepAlgoAPI_Fuse(body, _compound(ribs)).Shape()
    # a wavy rail along the back (a surface of linear extrusion, fused on the plate)
    pts = TColgp_Array1OfPnt(1, 6)
    for k in range(6):
        pts.SetValue(k + 1, gp_Pnt(20.0 + k * (length - 40.0) / 5, width - 9.0 + 2.0 * (-1) ** k, thickness))
    curve = GeomAPI_PointsToBSpline(pts).Curve()
    a, b = gp_Pnt(length - 20.0, width - 3.0, thickness), gp_Pnt(20.0, width - 3.0, thickness)
    first, last = curve.Value(curve.FirstParameter()), curve.Value(curve.LastParameter())
    edges = [BRepBuilderAPI_MakeEdge(curve).Edge(), BRepBuilderAPI_MakeEdge(last, a).Edge(),
             BRepBuilderAPI_MakeEdge(a, b).Edge(), BRepBuilderAPI_MakeEdge(b, first).Edge()]
    wire = BRepBuilderAPI_MakeWire()
    for e in edges:
        wire.Add(e)
    profile = BRepBuilderAPI_MakeFace(wire.Wire()).Face()
    rail = BRepPrimAPI_MakePrism(profile, gp_Vec(0, 0, 10.0)).Shape()
    fuse = BRepAlgoAPI_Fuse(body, rail)
    fuse.SimplifyResult()
    return fuse.Shape()


def filleted_box(radius: float, size: tuple[float, float, float] = (40.0, 30.0, 20.0)):
    """A box with every edge filleted: 26 faces (6 planes, 12 cylinders, 8 corner blends). A fillet far
    narrower than the tolerance is what real exports of small parts carry."""
    from OCP.BRepFilletAPI import BRepFilletAPI_MakeFillet
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox

    box = BRepPrimAPI_MakeBox(*size).Shape()
    fillet = BRepFilletAPI_MakeFillet(box)
    for edge in _edges(box):
        fillet.Add(radius, edge)
    return fillet.Shape()


def boss_plate():
    """A TopoDS_Shape of about 20 faces: a 60 x 40 x 8 mm plate with rounded corners (cylinders),
    a boss (cylinder) with a filleted base (torus) and a chamfered top (cone), a hole through the
    boss and two through the plate (cylinders), and a lofted knob underneath (B-spline)."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut, BRepAlgoAPI_Fuse
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeWire
    from OCP.BRepFilletAPI import BRepFilletAPI_MakeChamfer, BRepFilletAPI_MakeFillet
    from OCP.BRepOffsetAPI import BRepOffsetAPI_ThruSections
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
    from OCP.GC import GC_MakeCircle
    from OCP.gp import gp_Ax2, gp_Circ, gp_Dir, gp_Pnt

    up = gp_Dir(0, 0, 1)
    plate = BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), 60.0, 40.0, 8.0).Shape()
    fil = BRepFilletAPI_MakeFillet(plate)
    for e in _line_edges_along_z(plate):
        fil.Add(4.0, e)
    plate = fil.Shape()
    boss = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(30, 20, 7), up), 8.0, 7.0).Shape()
    body = BRepAlgoAPI_Fuse(plate, boss).Shape()
    fil = BRepFilletAPI_MakeFillet(body)
    for e in _circle_edges_at(body, 8.0, 8.0):
        fil.Add(2.0, e)
    body = fil.Shape()
    cham = BRepFilletAPI_MakeChamfer(body)
    for e in _circle_edges_at(body, 14.0, 8.0):
        cham.Add(1.5, e)
    body = cham.Shape()
    holes = [BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, y, -1), up), r, 20.0).Shape()
             for x, y, r in ((30, 20, 3.0), (10, 30, 2.5), (50, 10, 2.5))]
    body = BRepAlgoAPI_Cut(body, _compound(holes)).Shape()
    knob = BRepOffsetAPI_ThruSections(True, False)
    for z, r in ((0.5, 6.0), (-4.0, 4.0), (-7.0, 2.0)):
        circ = gp_Circ(gp_Ax2(gp_Pnt(15, 12, z), up), r)
        knob.AddWire(BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(GC_MakeCircle(circ).Value()).Edge()).Wire())
    knob.Build()
    return BRepAlgoAPI_Fuse(body, knob.Shape()).Shape()


def write_step(shape, path: str | Path, unit: str = "MM") -> Path:
    """Write shape as STEP (AP214) in the given length unit (MM, M, INCH, ...)."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    from flatten_cli.readers.step_files import _quiet

    path = Path(path)
    with _quiet():
        writer = STEPControl_Writer()
        Interface_Static.SetCVal_s("write.step.unit", unit)
        writer.Transfer(shape, STEPControl_AsIs)
        status = writer.Write(str(path))
    if status != IFSelect_RetDone:
        raise RuntimeError(f"could not write {path}")
    return path


def face_types(shape) -> dict[str, int]:
    from collections import Counter

    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    counts: Counter[str] = Counter()
    exp = TopExp_Explorer(shape, TopAbs_FACE)
    while exp.More():
        counts[str(BRepAdaptor_Surface(TopoDS.Face(exp.Current())).GetType()).split("_")[-1]] += 1
        exp.Next()
    return dict(counts)


if __name__ == "__main__":
    import time

    t = time.perf_counter()
    out = sys.argv[1]
    if len(sys.argv) > 2 and sys.argv[2] == "boss":
        shape = boss_plate()
    else:
        shape = bracket(int(sys.argv[2]) if len(sys.argv) > 2 else 1, int(sys.argv[3]) if len(sys.argv) > 3 else 2)
    write_step(shape, out)
    types = face_types(shape)
    print(f"{out}: {sum(types.values())} faces {types} in {time.perf_counter() - t:.1f} s")
