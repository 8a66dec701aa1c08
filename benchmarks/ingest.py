"""Ingest throughput (parse + forward kinematics) against bvhio, and linearity in the frame count.

    /work/venv/bin/python benchmarks/ingest.py [--limit N] [--repeat R]

Reference: bvhio's readAsHierarchy + loadPose path on the same files in the same run, reading
every joint's PositionWorld each frame (so its FK is really done). Ours: mocap.bvh.read_bvh (unit
detection included) + Clip.world(). Goal: at least 20x bvhio's frames per second, and a file with
10x the frames (motion rows repeated) taking at most 12x the time.
Data: ../shared/mocap/ next to the repository (all 166 clips unless --limit). Times are the
process's CPU seconds (time.process_time), best of --repeat runs for ours, one run for bvhio.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from mocap.bvh import read_bvh

# CPU time of this process: both readers are single-threaded, and other jobs on a shared machine
# then slow neither side's figure (wall time under load made 10x files look 15x slower).
_clock = time.process_time

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "mocap"


def ours(paths: list[Path]) -> tuple[int, float]:
    """(frames, seconds) to read and FK every file with mocap."""
    t0 = _clock()
    frames = 0
    for p in paths:
        clip = read_bvh(p)
        clip.world()
        frames += clip.n_frames
    return frames, _clock() - t0


def bvhio_path(paths: list[Path]) -> tuple[int, float]:
    """(frames, seconds) to read every file with bvhio and pose every frame."""
    import bvhio

    t0 = _clock()
    frames = 0
    for p in paths:
        root = bvhio.readAsHierarchy(str(p))
        joints = [j for j, _, _ in root.layout()]
        n = len(root.Keyframes)
        for f in range(n):
            root.loadPose(f, recursive=True)
            for j in joints:
                j.PositionWorld  # noqa: B018 (the world position is what FK computes)
        frames += n
    return frames, _clock() - t0


def repeated_file(src: Path, times: int, folder: Path) -> Path:
    """A copy of `src` whose motion rows are repeated `times` times (Frames: updated)."""
    text = src.read_text()
    head, motion = text.split("MOTION", 1)
    lines = motion.strip("\n").split("\n")
    frames_line, time_line, rows = lines[0], lines[1], [r for r in lines[2:] if r.strip()]
    n = int(frames_line.split()[1])
    assert n == len(rows)
    out = folder / f"{src.stem}_x{times}.bvh"
    out.write_text(
        head
        + "MOTION\n"
        + f"Frames: {n * times}\n"
        + time_line
        + "\n"
        + "\n".join(rows * times)
        + "\n"
    )
    return out


def best_pair(small: Path, big: Path) -> tuple[float, float]:
    """Best-of-many times of the two files, runs interleaved so both see the same machine load;
    small files get more runs (a noisy machine shows in short timings most)."""
    t_small, t_big = ours([small])[1], ours([big])[1]
    runs = int(min(40, max(5, 1.0 / max(t_big, 1e-3))))
    for _ in range(runs):
        t_small = min(t_small, ours([small])[1])
        t_big = min(t_big, ours([big])[1])
    return t_small, t_big


def report(label: str, frames: int, t_ours: float, t_ref: float) -> None:
    fps_ours, fps_ref = frames / t_ours, frames / t_ref
    print(f"{label}: {frames} frames")
    print(f"  mocap (read_bvh + world):           {t_ours:8.3f} s {fps_ours:10,.0f} frames/s")
    print(f"  bvhio (readAsHierarchy + loadPose): {t_ref:8.3f} s {fps_ref:10,.0f} frames/s")
    print(f"  speed-up: {fps_ours / fps_ref:.1f}x (goal >= 20x)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, default=None, help="use only the first N files")
    parser.add_argument("--repeat", type=int, default=3, help="runs of ours; the best counts")
    args = parser.parse_args()

    paths = sorted(SHARED.rglob("*.bvh"))[: args.limit]
    if not paths:
        raise SystemExit(f"no BVH files under {SHARED}")
    size = sum(p.stat().st_size for p in paths) / 1e6
    print(f"files: {len(paths)} ({size:.1f} MB) under {SHARED}")
    ours([paths[0]])  # warm imports
    totals = {"ours": [0, 0.0], "bvhio": [0, 0.0]}
    for group in sorted({p.parent for p in paths}):
        files = [p for p in paths if p.parent == group]
        runs = [ours(files) for _ in range(args.repeat)]
        frames, t_ours = min(runs, key=lambda r: r[1])
        frames_ref, t_ref = bvhio_path(files)
        assert frames == frames_ref, (frames, frames_ref)
        for key, t in (("ours", t_ours), ("bvhio", t_ref)):
            totals[key][0] += frames
            totals[key][1] += t
        report(f"{group.name} ({len(files)} files)", frames, t_ours, t_ref)
    report("all", totals["ours"][0], totals["ours"][1], totals["bvhio"][1])

    print("linearity (10x the motion rows; best of 5-40 interleaved runs):")
    with tempfile.TemporaryDirectory() as tmp:
        for name in (
            "cmu/07_03.bvh",
            "bandai-namco/dataset-2_walk_normal_001.bvh",
            "cmu/01_01.bvh",
        ):
            src = SHARED / name
            if not src.exists():
                continue
            big = repeated_file(src, 10, Path(tmp))
            n1 = read_bvh(src).n_frames
            t1, t10 = best_pair(src, big)
            print(
                f"  {name}: {n1} frames {t1 * 1e3:7.1f} ms, {10 * n1} frames {t10 * 1e3:7.1f} ms,"
                f" ratio {t10 / t1:.2f} (goal <= 12)"
            )


if __name__ == "__main__":
    main()
