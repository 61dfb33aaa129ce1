"""The comparison methods of the paper, behind one small interface the pipeline dispatches on.

Each module ``flatten_cli.methods.<name>`` has a function ``flatten(surface, options, margin)``
returning a MethodResult: the flat pieces before layout, the 3D vertex table they index, and
what the report needs. The divide-and-conquer core (``dc``) stays in the pipeline.

    elber     ruled stripes u' = u, split at the normal-curvature maxima (Elber 1995)
    hoschek   surfaces of revolution: k gores of isosceles trapezoids (Hoschek 1998)
    gaussian  one piece: front layout, edge-strain relaxation, darts (Calladine; McCartney 1999)
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..options import Method

if TYPE_CHECKING:
    from ..model import FlatPiece
    from ..options import Options
    from ..stripes import Stripe
    from ..surface import GridSurface

__all__ = ["MethodResult", "MethodFunction", "method_function", "COMPARISON_METHODS"]

COMPARISON_METHODS = (Method.gaussian, Method.elber, Method.hoschek)


@dataclass
class MethodResult:
    """What a method hands the pipeline.

    points_3d : (N, 3) float  every 3D vertex; FlatPiece.vertex_ids index it (shared along seams)
    pieces    : flat pieces before layout, each a connected triangulation with a simple outline
    direction : which iso-curves bound the pieces ("u" | "v"), or "none" (one-piece methods)
    stripes   : the stripes of a strip method (Elber), from which the summary is taken as for dc;
                empty for the others, whose summary comes from the pieces
    details   : method-specific figures for the report (``report["method_details"]``)
    """

    points_3d: np.ndarray
    pieces: list[FlatPiece]
    direction: str
    stripes: list[Stripe] = field(default_factory=list)
    details: dict[str, Any] = field(default_factory=dict)


MethodFunction = Callable[["GridSurface", "Options", float], MethodResult]


def method_function(method: Method) -> MethodFunction:
    """The ``flatten`` function of a comparison method (imported on first use)."""
    if method not in COMPARISON_METHODS:
        raise ValueError(f"{method.value} is not a comparison method")
    module = importlib.import_module(f"{__name__}.{method.value}")
    function: MethodFunction = module.flatten
    return function
