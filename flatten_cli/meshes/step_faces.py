"""A STEP file divided into its faces: each face is flattened on its own, in its own (u, v) when
its trim curves leave the whole parameter box, else as the sections of its own mesh (only the
part inside the trim curves). Pieces are named by face: F4-S01 is stripe 1 of face 4."""

from __future__ import annotations

from typing import Any

from ..options import Options
from ..readers.base import MeshInput, StepInput, validate_mesh
from ..surface import GridSurface
from .regions import Part

__all__ = ["step_parts"]


def step_parts(data: StepInput, options: Options) -> tuple[list[Part], dict[str, Any]]:
    from .runs import mesh_parts

    parts: list[Part] = []
    faces_info = []
    for face in data.faces:
        name = f"F{face.tag}"
        if face.inside.all():
            surface = GridSurface(face.grid)
            parts.append(Part(name, "face", surface, None, margin=surface.interpolation_gap(),
                              info={"face": face.tag, "type": face.kind, "sampled": "grid in (u, v)"}))
            faces_info.append({"face": face.tag, "type": face.kind, "as": "grid"})
            continue
        mesh: MeshInput = validate_mesh(data.path, face.mesh_vertices, face.mesh_triangles)
        sub, _ = mesh_parts(mesh, options)
        for k, part in enumerate(sub, start=1):
            part.name = f"{name}B{k}" if len(sub) > 1 else name
            part.kind = "face"
            part.info.update({"face": face.tag, "type": face.kind, "sampled": "trimmed: sections of its mesh"})
            parts.append(part)
        faces_info.append({"face": face.tag, "type": face.kind, "as": "trimmed mesh", "runs": len(sub)})
    return parts, {"faces": faces_info, "units": data.units}
