"""`pipeline synth -o clips/`: write the built-in synthetic clips as BVH files and list them."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from mocap import quat
from mocap.bvh import read_bvh
from mocap.errors import ConfigError
from mocap.skeleton import Clip
from mocap.synth import SYNTH_UNIT, default_clips_dir, synth_clips, write_synthetic_clips
from mocap.writer import WRITE_UNITS
from pipeline.argtypes import seed
from pipeline.outputs import output_files, output_folder

HELP = "write procedural stand/walk/run/turn clips as BVH files (the default data of every stage)"
EXAMPLE = "pipeline synth -o clips/ --seed 0"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        help="folder to write the .bvh files into (default: the cache folder the other stages "
        "read when given no clips, written once for seed 0)",
    )
    parser.add_argument("--seed", type=seed, default=0, help="random seed of the clip variations")
    parser.add_argument(
        "--unit",
        choices=sorted(WRITE_UNITS),
        default=SYNTH_UNIT,
        help=f"length unit of the files (default {SYNTH_UNIT}; Blender imports meters as-is)",
    )


def clip_table(clips: list[Clip], paths: list[Path]) -> pd.DataFrame:
    """One row per clip: frames, seconds, fps, net travel (m), mean ground speed along the path
    (m/s, the root's ground track sampled every half second) and heading change (deg)."""
    rows = []
    for clip, path in zip(clips, paths, strict=True):
        root = clip.root_positions
        travel = float(np.linalg.norm(root[-1, [0, 2]] - root[0, [0, 2]]))
        step = max(1, int(round(clip.fps / 2)))
        track = np.concatenate([root[::step, [0, 2]], root[-1:, [0, 2]]])
        path_len = float(np.linalg.norm(np.diff(track, axis=0), axis=1).sum())
        heading = np.unwrap(quat.heading(clip.rotations[:, 0]))
        # Average over the first and last second: the pelvis yaws back and forth within a stride.
        n = max(1, min(int(round(clip.fps)), clip.n_frames // 3))
        turn = float(np.degrees(heading[-n:].mean() - heading[:n].mean()))
        rows.append(
            {
                "clip": clip.name,
                "frames": clip.n_frames,
                "seconds": round(clip.duration, 2),
                "fps": round(clip.fps, 2),
                "travel_m": round(travel, 2),
                "speed_m_s": round(path_len / clip.duration, 2) if clip.duration > 0 else 0.0,
                "turn_deg": round(turn, 1),
                "file": str(path),
            }
        )
    return pd.DataFrame(rows)


def run(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise ConfigError(f"--seed must be a whole number >= 0, got {args.seed}")
    if args.output is None:
        if args.seed != 0 or args.unit != SYNTH_UNIT:
            raise ConfigError(
                "--seed and --unit need -o FOLDER (the cache folder holds seed 0 in meters)"
            )
        folder = default_clips_dir()
        paths = sorted(folder.glob("*.bvh"))
        clips = [read_bvh(p) for p in paths]
    else:
        if args.output.exists() and not args.output.is_dir():
            raise ConfigError(f"{args.output}: exists and is not a folder")
        output_folder(args.output)  # at once, before the clips are made
        clips = synth_clips(seed=args.seed)
        output_files(args.output, [f"{c.name}.bvh" for c in clips])  # all before the first
        paths = write_synthetic_clips(args.output, seed=args.seed, unit=args.unit)
        folder = args.output
    table = clip_table(clips, paths)
    print(table.to_string(index=False))
    unit = SYNTH_UNIT if args.output is None else args.unit
    print(f"wrote {len(paths)} clips ({unit}) to {folder}", file=sys.stderr)
    return 0
