"""vortex-world: check a world file and list what is in it; draw its top view, with the track,
the obstacle detections and the hull's closest approaches of a recorded run; ``generate`` draws
a random course from a seed (:mod:`vortex_sim.world_gen`)."""
from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Sequence

from vortex_common.cliutil import ArgumentParser, run_cli

from .world import World, hull_clearances
from .world_file import load_world
from .world_gen import SEED_MAX, parse_seed, world_yaml

PROG = "vortex-world"


def describe(world: World) -> str:
    """The world as text: basin, dock, every object, pinger and obstacle."""
    b, d = world.basin, world.dock
    lo, hi = b.outline.min(axis=0), b.outline.max(axis=0)
    lines = [f"{world.name}: {world.description}",
             f"  basin: {len(b.outline)} corners, north {lo[0]:g}..{hi[0]:g} m, east "
             f"{lo[1]:g}..{hi[1]:g} m, bottom {b.bottom:g} m",
             f"  dock: launch point [{d.launch_point[0]:g}, {d.launch_point[1]:g}], heads "
             f"{_deg(world.start_yaw('heads')):.0f} deg, tails {_deg(world.start_yaw('tails')):.0f} deg",
             f"  {'object':<15} {'class':<14} {'kind':<12} {'north':>7} {'east':>7} {'down':>6} "
             f"{'yaw':>6}"]
    for o in world.objects:
        x, y, z = o.position
        lines.append(f"  {o.name:<15} {o.cls:<14} {o.kind:<12} {x:7.2f} {y:7.2f} {z:6.2f} "
                     f"{_deg(o.yaw):6.1f}")
    for p in world.pingers:
        x, y, z = p.position
        lines.append(f"  {p.name:<30} {p.frequency_hz:12g} Hz {x:7.2f} {y:7.2f} {z:6.2f}")
    for ob in world.obstacles:
        lines.append(f"  obstacle {ob.name}: radius {ob.radius:g} m at {ob.depth:g} m, "
                     f"{len(ob.waypoints)} waypoints, {ob.speed:g} m/s from {ob.start:g} s"
                     + (", looping" if ob.loop else ""))
    return "\n".join(lines)


def _deg(a: float) -> float:
    """[rad] -> [deg] in [0, 360), no -0."""
    return round(math.degrees(a) % 360.0, 6) % 360.0 + 0.0


def _generate(argv: Sequence[str]) -> int:
    """``vortex-world generate --seed N [--out FILE]``: the course of seed N, to stdout or FILE."""
    ap = ArgumentParser(prog=f"{PROG} generate", description="Draw a RoboSub 2019 course from a "
                        "seed (the same seed, the same file) and write it.")
    ap.add_argument("--seed", required=True, help=f"an integer in 0..{SEED_MAX}")
    ap.add_argument("--out", metavar="FILE", help="write the world file here (default: stdout)")
    a = ap.parse_args(argv)
    text = world_yaml(parse_seed(a.seed, "--seed"))
    if a.out is None:
        sys.stdout.write(text)
        return 0
    if not a.out.endswith((".yaml", ".yml")):
        raise ValueError(f"--out: '{a.out}' should end in .yaml")
    out = Path(a.out)
    if out.parent and not out.parent.is_dir():
        raise ValueError(f"--out: no folder {out.parent}")
    out.write_text(text)
    world = load_world(out)
    print(f"{PROG}: {out}: {world.description}")
    return 0


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["generate"]:
        return _generate(argv[1:])
    ap = ArgumentParser(prog=PROG, description=__doc__.splitlines()[0],
                        epilog=f"{PROG} generate --seed N [--out FILE]: draw a random course "
                        "(generated:N names it in a scenario without a file)")
    ap.add_argument("world", help="world file, a name in config/worlds/, or generated:N")
    ap.add_argument("--bag", metavar="FILE.mcap", help="a recorded run in this world: its track, "
                    "obstacle detections and the hull's closest approaches")
    ap.add_argument("--png", metavar="FILE.png", help="draw the top view here")
    a = ap.parse_args(argv)
    if a.png and not a.png.endswith(".png"):
        raise ValueError(f"--png: '{a.png}' should end in .png")
    world = load_world(a.world)
    print(describe(world))
    t = eta = None
    detections, approaches = [], []
    if a.bag:
        from .bag_metrics import read_detections, read_track
        from .shapes import load_hull
        from .sil_summary import format_approaches
        t, eta = read_track(a.bag)
        approaches = hull_clearances(world, load_hull(), t, eta)
        print("\n".join(format_approaches(approaches)))
        detections = read_detections(a.bag)
    if a.png:
        from .plots import save
        from .world_plot import course_figure
        save(course_figure(world, t, eta, detections, approaches=approaches), a.png)
        print(f"{PROG}: figure {a.png}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``vortex-world``."""
    return run_cli(PROG, _main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
