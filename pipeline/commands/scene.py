"""`pipeline scene NAME --t 3.0 -o scene.png`: describe a scene at a time and draw it from above."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from control.agent.layout import TRAINING_SPEC
from control.agent.state import current_state
from control.world.planner import plan
from control.world.reward import reward_terms
from control.world.scenario import random_scenario
from control.world.scenes import list_scenes, load_scene
from control.world.sight import enemy_sees
from mocap.errors import ConfigError
from pipeline.outputs import output_file

HELP = "show a scene (crates, enemies' sight, planner path, the agent's state) at a time"
EXAMPLE = "pipeline scene crate-push --t 3.0 -o scene.png   (or: pipeline scene --list)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scene",
        nargs="?",
        help="a shipped scene name (see --list), random-SEED for a training scenario, or a path "
        "to a scene .toml file",
    )
    parser.add_argument("--list", action="store_true", help="list the shipped scenes and exit")
    when = parser.add_mutually_exclusive_group()
    when.add_argument("--t", type=float, default=None, help="time in seconds (default 0)")
    when.add_argument("--frame", type=int, default=None, help="time as a frame number")
    parser.add_argument("-o", "--output", type=Path, default=None, help="PNG picture to write")
    parser.add_argument(
        "--agent",
        default=None,
        help="agent position X,Z in meters (default: the scene's start; write --agent=-1,2 "
        "when X is negative)",
    )
    parser.add_argument(
        "--heading", type=float, default=None, help="agent heading in degrees (default: start's)"
    )
    parser.add_argument(
        "--state",
        default="full",
        choices=["full", "no-obstacles", "no-enemies"],
        help="state layout to report (default full)",
    )


def _scene(name: str):
    if name.startswith("random-") and name[7:].isdigit():
        return random_scenario(int(name[7:]))
    return load_scene(name)


def _agent(text: str | None, default: np.ndarray) -> np.ndarray:
    if text is None:
        return np.asarray(default, dtype=float)
    try:
        x, z = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"--agent: expected X,Z in meters, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(z)):
        raise ConfigError(f"--agent: expected finite numbers, got {text!r}")
    return np.array([x, z])


def scene_table(scene, t: float) -> pd.DataFrame:
    """One row per crate and enemy at time t: where it is, how it moves, whether it is present."""
    snap = scene.world.at(t)
    rows = []
    for i, c in enumerate(scene.world.crates):
        rows.append(
            {
                "thing": f"crate {c.name or i}",
                "x_m": snap.crates.centers[i, 0],
                "z_m": snap.crates.centers[i, 1],
                "heading_deg": math.degrees(snap.crates.headings[i]),
                "speed_m_s": float(np.hypot(*snap.crate_velocity[i])),
                "size_m": f"{c.size[0]:.2f} x {c.size[1]:.2f}",
                "present": True,
            }
        )
    for i, e in enumerate(scene.world.enemies):
        rows.append(
            {
                "thing": f"enemy {e.name or i}",
                "x_m": snap.enemy_position[i, 0],
                "z_m": snap.enemy_position[i, 1],
                "heading_deg": math.degrees(snap.enemy_heading[i]),
                "speed_m_s": float(np.hypot(*snap.enemy_velocity[i])),
                "size_m": f"fov {math.degrees(e.fov):g} deg",
                "present": bool(snap.enemy_present[i]),
            }
        )
    table = pd.DataFrame(rows)
    return table.round(2) if len(table) else table


def run(args: argparse.Namespace) -> int:
    if args.list:
        for name in list_scenes():
            s = load_scene(name)
            print(f"{name:12s} {s.frames:5d} frames  {s.description}")
        return 0
    if not args.scene:
        raise ConfigError("give a scene name, random-SEED or a .toml path (see --list)")
    if args.output is not None and args.output.suffix.lower() != ".png":
        raise ConfigError(f"{args.output}: the picture must be a .png file")
    output_file(args.output, inputs=[args.scene])
    scene = _scene(args.scene)
    if args.frame is not None:
        last = int(86400 * scene.fps)  # a day, as for --t
        if not 0 <= args.frame <= last:
            raise ConfigError(f"--frame must be a frame number in [0, {last}], got {args.frame}")
        t = args.frame / scene.fps
    else:
        t = 0.0 if args.t is None else args.t
        if not (math.isfinite(t) and 0 <= t <= 86400):
            raise ConfigError(f"--t must be a time in seconds in [0, 86400], got {args.t}")
    agent = _agent(args.agent, scene.start)
    if args.heading is not None and not math.isfinite(args.heading):
        raise ConfigError(f"--heading must be a finite number of degrees, got {args.heading}")
    heading = scene.start_heading if args.heading is None else math.radians(args.heading)
    spec = TRAINING_SPEC.with_mode(args.state)  # the layout trained controllers use

    snap = scene.world.at(t)
    p = plan(snap, scene.target, scene.world.agent_radius)
    wp = p.query(agent[None])
    terms = reward_terms(snap, agent[None], wp.point)
    state = current_state(spec, snap, agent, heading, False)  # a walking agent: standing bit 0
    print(f"scene {scene.name}: t = {t:.2f} s (frame {round(t * scene.fps)}), {scene.description}")
    table = scene_table(scene, t)
    if len(table):
        print(table.to_string(index=False))
    route = p.path(agent)
    length = float(np.hypot(*np.diff(route, axis=0).T).sum())
    reach = "reachable" if wp.reachable[0] else "UNREACHABLE (heading for the closest point)"
    print(
        f"agent at ({agent[0]:.2f}, {agent[1]:.2f}) heading {math.degrees(heading):.0f} deg; "
        f"target ({scene.target[0]:.2f}, {scene.target[1]:.2f}) {reach}; "
        f"path {length:.2f} m via {len(route) - 2} waypoints; next waypoint "
        f"({wp.point[0, 0]:.2f}, {wp.point[0, 1]:.2f})"
    )
    seen_by = np.flatnonzero(enemy_sees(snap, agent[None])[0]).tolist()
    print(
        f"I = {int(terms.intersect[0])}, F = {int(terms.seen[0])}"
        f"{' (seen by enemy ' + ', '.join(map(str, seen_by)) + ')' if seen_by else ''}, "
        f"||y - p|| = {terms.distance[0]:.2f} m; state ({spec.mode}, {spec.dim}): "
        + "".join(str(int(v)) for v in state)
    )
    if args.output is not None:
        from pipeline.plots.world import plot_scene

        plot_scene(scene, t, args.output, agent=agent, heading=heading, spec=spec, planned=p)
        print(f"wrote {args.output}", file=sys.stderr)
    return 0
