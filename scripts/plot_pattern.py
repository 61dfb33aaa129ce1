"""Draw a run's flat pattern (from NAME.stripes.obj) as a PNG: outlines, rulings and labels.

usage: python scripts/plot_pattern.py RUN_DIR/NAME.stripes.obj OUT.png [--rulings]

The drawing lives in flatten_cli.preview (`flatten run --preview` writes NAME.pattern.png
from the pattern itself); this script draws the same from an OBJ written earlier.
"""

from __future__ import annotations

import sys
from pathlib import Path

from flatten_cli.preview import draw_flat, flat_drawings_from_obj


def main() -> None:
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    obj, png = Path(sys.argv[1]), Path(sys.argv[2])
    pieces = flat_drawings_from_obj(obj)
    title = f"{obj.name.split('.')[0]}: {len(pieces)} developable pieces"
    draw_flat(pieces, png, title, rulings="--rulings" in sys.argv)


if __name__ == "__main__":
    main()
