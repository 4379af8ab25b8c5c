"""Regenerate the sample designs ``samples/*.json`` (and their pictures) from authoring recipes.

    python samples/build.py            # write samples/*.json
    python samples/build.py --images   # also docs/img/<name>.png and docs/samples.md

Each sample is a list of the safe building blocks of :mod:`planner.authoring` — simple folds of
the whole stack, pleats, box corners and corner legs — so a rigid motion from flat exists, and the designs
reuse the same base lines (x, y = 2 and 6 on 8 × 8; the 4 × 4 tray is the 8 × 8 tray at half
scale) so multi-design plans share hinges and groups, as the paper's do (An et al. 2011, §4).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from planner.authoring import Box, Fold, Legs, Pleat, author  # noqa: E402

#: name -> (nx, ny, operations, description, picture view (elev, azim))
RECIPES = {
    "tray": (
        4,
        4,
        [Box((1, 1, 3, 3), 1, flaps="inside")],
        "A 4 × 4 tray: a 2 × 2 base with walls one unit high on all four sides (valleys, +90°). "
        "Each corner square folds in half along its diagonal (−180°) into a two-layer triangle "
        "that tucks inside against the next wall (+180°) — the checked reference of docs/design.md §2; "
        "the sheet corner (0,0) lands on a wall-top midpoint.",
        (28, -60),
    ),
    "tray8": (
        8,
        8,
        [Box((2, 2, 6, 6), 2, flaps="inside")],
        "The tray at 8 × 8: a 4 × 4 base with walls two units high and the corner flaps tucked "
        "inside, exactly the 4 × 4 tray refined by 2 (every hinge of the tray becomes two), so "
        "it shares every crease line with the tray and its base lines with the table.",
        (28, -60),
    ),
    "cup": (
        8,
        8,
        [Box((3, 3, 5, 5), 3, flaps="outside", tuck=True)],
        "A cup that holds water: a 2 × 2 base and four walls three units high, closed at every "
        "corner by the corner square folded into a two-layer flap. The flaps are taller than the "
        "base is wide, so they fold against the outside of the walls (diagonal +180°, hinge "
        "−180°); tucked inside they would sweep through the walls on the way (docs/design.md §3.2 (d)). "
        "A flap three units long would reach one unit past its two-unit wall, so that last unit "
        "folds back over the flap (both layers, ±180°, along the wall's far edge): every flap "
        "lies flat on the outside of its wall, and the cup is a clean 2 × 2 × 3 box.",
        (30, -55),
    ),
    "table": (
        8,
        8,
        [Legs((2, 2, 6, 6))],
        "A table on four straight legs. The sheet's four edge strips, two units wide, fold under a "
        "flat 4 × 4 top (−180°), and at each corner of the top the sheet beyond it — the 2 × 2 "
        "corner square folded in half along its diagonal (−180°) and the two strip triangles "
        "next to it, cut off by the 45° lines from the top's corner to the sheet's edge (+90° on "
        "those face-down layers) — stands straight down as a vertical panel in the plane of the "
        "top's diagonal (`Legs`, a three-dimensional corner gadget: simple folds cannot split an "
        "edge into a leg and a gap). The panel's outer edge, the corner square's diagonal, is a "
        "vertical leg 2√2 long under each corner of the top, the panel its brace along the "
        "diagonal underneath; the four feet stand on one floor under the four corners.",
        (15, -60),
    ),
    "boat": (
        8,
        8,
        [
            Fold((8, 2), (0, 2), -180.0),
            Fold((0, 6), (8, 6), -180.0),
            Box((1, 3, 7, 5), 1, flaps="inside"),
        ],
        "A flat-bottomed boat (a punt): first the two outer strips fold under the sheet along "
        "y = 2 and y = 6 (simple folds), then the doubled sheet folds into a long hull — a 6 × 2 "
        "bottom with sides and ends one unit high, its corner flaps tucked inside. Every layer of "
        "the hull carries the box's creases, with mountain and valley swapped on the layer lying "
        "face down.",
        (30, -65),
    ),
    "bench": (
        8,
        8,
        [
            Fold((1, 0), (1, 8), -90.0),
            Fold((3, 8), (3, 0), 90.0),
            Fold((5, 8), (5, 0), -180.0),
        ],
        "A bench from three parallel folds across the sheet: a front leg one unit high "
        "(x = 1, mountain), a seat two units deep, a back rising two units above the seat "
        "(x = 3, valley), and the rest of the sheet folded down behind the back (x = 5, −180°) "
        "into the back legs, which reach the same floor as the front leg.",
        (25, -125),
    ),
    "airplane": (
        8,
        8,
        [
            Fold((4, 8), (8, 4), 180.0),
            Fold((8, 4), (4, 0), 180.0),
            Fold((0, 4), (8, 4), 180.0),
            Fold((8, 2), (0, 2), -90.0, only=(0, 0, 8, 4)),
            Fold((8, 2), (0, 2), 90.0, only=(0, 4, 8, 8)),
        ],
        "A paper airplane of simple folds: the two corners of the nose edge fold to the centre "
        "line (diagonal valleys), the sheet folds in half along the centre line with the flaps "
        "inside, and the two wings fold out at 90° on either side of a fuselage two units deep — "
        "the wing fold crosses every layer of the stack, mountain on some and valley on others.",
        (25, -60),
    ),
    "elephant": (
        8,
        8,
        [
            Fold((8, 4), (4, 0), -180.0),
            Fold((4, 8), (8, 4), -180.0),
            Fold((8, 2), (0, 2), 180.0),
            Fold((0, 6), (8, 6), 180.0),
            Fold((2, 2), (0, 4), -90.0),
            Fold((0, 4), (2, 6), -90.0),
            Fold((4, 2), (6, 4), -90.0, only=(6, 0, 8, 2)),
            Fold((6, 4), (4, 6), -90.0, only=(6, 6, 8, 8)),
            Fold((6, 8), (6, 0), -90.0),
            Fold((7, 8), (7, 0), 90.0),
        ],
        "An elephant: a table-like body on four legs, with a head and a trunk. The two front "
        "corners of the sheet fold under along 45° lines to a point at the front (like an "
        "airplane's nose), then the side strips fold over the back (simple folds, ±180°), leaving "
        "a flat back four units wide and six long. The back corners fold down (−90°) into the "
        "hind legs; the tips of the two front flaps — free layers under the body — fold down on "
        "their own (`only`) into the forelegs, so all four feet stand on one floor √2 below the "
        "back. The point folds down at x = 6 into the head, one unit high, and its last unit "
        "bends forward (+90°) as the trunk, held above the floor; head and trunk (two units "
        "along the sheet) are longer than a leg.",
        (8, -70),
    ),
}


def build(name: str):
    """The sample ``name`` from its recipe, with its root tile (planner.samples.SAMPLE_ROOTS)."""
    import dataclasses

    from planner.samples import SAMPLE_ROOTS, root_tile

    nx, ny, ops, description, _ = RECIPES[name]
    design = author(name, nx, ny, ops, description)
    return dataclasses.replace(design, root=root_tile(design.sheet, SAMPLE_ROOTS[name]))


def main(argv: list[str]) -> int:
    """``python samples/build.py [--images] [NAME ...]``: write the named samples (default all)."""
    from planner.formats.design_json import write_design_json

    images = "--images" in argv
    names = [a for a in argv if not a.startswith("--")] or list(RECIPES)
    for name in names:
        design = build(name)
        (HERE / f"{name}.json").write_text(write_design_json(design), encoding="utf-8")
        print(f"samples/{name}.json: {len(design.creases)} creased hinges")
    if images:
        write_images(names)
    return 0


def measure(name: str) -> dict:
    """Creases, phases, continuous plan time (s) and whether the phased plan executes
    (docs/design.md §3.2, §3.3, §3.9) for one sample."""
    import time

    from planner.continuous import continuous_plan
    from planner.discrete import phase_plan
    from planner.execution import commands_of, simulate_execution
    from planner.samples import load_sample

    design = load_sample(name)
    t = time.perf_counter()
    motion = continuous_plan(design)
    seconds = time.perf_counter() - t
    phases = phase_plan(motion)
    execution = simulate_execution(design, commands_of(phases))
    return {"creases": len(design.creases), "phases": len(phases.phases), "seconds": seconds,
            "reached": execution.reached}


def measured_table() -> list[str]:
    """docs/samples.md's table: one row per sample, as :func:`measure` finds it on this machine."""
    rows = [
        "Measured by `python samples/build.py --images` (2 shared cores): continuous plan time, the "
        "phases of its discrete plan, and whether the execution simulator reaches the design when "
        "it runs those phases (`simulate_execution(design, commands_of(phase_plan(motion)))`).",
        "",
        "| sample | creases | phases | continuous plan | executes |",
        "|---|---|---|---|---|",
    ]
    for name in RECIPES:
        m = measure(name)
        rows.append(f"| `{name}` | {m['creases']} | {m['phases']} | {m['seconds']:.2f} s | "
                    f"{'yes' if m['reached'] else 'no'} |")
        print(rows[-1])
    return rows


def write_images(names: list[str] | None = None) -> None:
    """Pictures of the named samples (default all) and docs/samples.md (always every sample)."""
    from planner.folded_state import folded_state
    from planner.render import render_png
    from planner.samples import load_sample

    lines = [
        "# Sample designs",
        "",
        "The bundled samples (`selffold samples`; files in `samples/`, regenerated by "
        "`python samples/build.py --images`). Each is built by the authoring helper "
        "(`planner/authoring.py`) from simple folds of the whole stack, pleats, box corners and corner "
        "legs, "
        "every crease at ±90° or ±180°, and folds to a closed state (residual ≤ 1e-9) with no two "
        "tiles crossing, and the project's continuous planner (`planner/continuous.py`) finds a rigid "
        "motion from flat to each. Pictures are rendered by `planner/render.py`: the sheet's top "
        "side paper white, its bottom side grey-green, mountains red, valleys blue.",
        "",
        *measured_table(),
        "",
    ]
    for name, (nx, ny, ops, description, view) in RECIPES.items():
        design = load_sample(name)
        state = folded_state(design)
        if names is None or name in names:
            render_png(state, ROOT / "docs" / "img" / f"{name}.png", title=f"{name} ({nx} × {ny})", view=view)
            print(f"docs/img/{name}.png")
        recipe = ", ".join(f"`{op!r}`" for op in ops)
        lines += [
            f"## {name}",
            "",
            f"![{name}](img/{name}.png)",
            "",
            description,
            "",
            f"{nx} × {ny} sheet, {len(design.creases)} creased hinges, closure residual "
            f"{state.max_closure:.1e}. Recipe: {recipe}.",
            "",
        ]
    (ROOT / "docs" / "samples.md").write_text("\n".join(lines), encoding="utf-8")
    print("docs/samples.md")


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
