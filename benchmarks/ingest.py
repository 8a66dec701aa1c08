"""Ingest throughput (parse + forward kinematics) against pybvh and bvhio, and linearity in the
frame count.

    /work/venv/bin/python benchmarks/ingest.py [--limit N] [--repeat R]

References, on the same files in the same run: pybvh 0.9 (`read_bvh_file` + `joint_positions()`,
vectorized numpy; install it with `pip install pybvh==0.9.*`, it is no dependency of skulk) and
bvhio's readAsHierarchy + loadPose path, reading every joint's PositionWorld each frame (so its FK
is really done). Ours: mocap.bvh.read_bvh (unit detection included) + Clip.world(), with the
compiled kernels (mocap._native) when they are built, and beside it the same without them (the
numpy path: np.loadtxt and numpy's Euler conversion). Goals: at least 3x pybvh's frames per second
on the CMU clips (pybvh cannot read the Bandai Namco files: it refuses position channels on joints
other than the root), at least 20x bvhio's, and a file with 10x the frames (motion rows repeated)
taking at most 12x the time.
Data: ../shared/mocap/ next to the repository (all 166 clips unless --limit). Times are the
process's CPU seconds (time.process_time), best of --repeat interleaved runs for ours and pybvh,
one run for bvhio.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from mocap import bvh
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


def pybvh_path(paths: list[Path]) -> tuple[int, float] | str:
    """(frames, seconds) to read every file with pybvh and compute every frame's joint positions,
    or why pybvh cannot (not installed, or the first file it refuses)."""
    try:
        import pybvh
    except ImportError:
        return "pybvh is not installed (pip install pybvh==0.9.*)"
    t0 = _clock()
    frames = 0
    for p in paths:
        try:
            bvh = pybvh.read_bvh_file(p)
        except ValueError as exc:
            return f"pybvh cannot read {p.name}: {str(exc).split(':')[-1].strip()[:90]}"
        bvh.joint_positions()
        frames += bvh.frame_count
    return frames, _clock() - t0


def ours_numpy(paths: list[Path]) -> tuple[int, float]:
    """ours() without the compiled kernels: np.loadtxt parses, numpy converts the angles."""
    native, bvh._native = bvh._native, None
    try:
        return ours(paths)
    finally:
        bvh._native = native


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


def report(label: str, frames: int, t_ours: float, refs: dict[str, float | str]) -> None:
    print(f"{label}: {frames} frames")
    rows = [("mocap (read_bvh + world)", t_ours, "")]
    if isinstance(refs.get("numpy"), float):
        rows.append(("mocap without mocap._native (numpy)", refs["numpy"], ""))
    for name, call in (
        ("pybvh", "read_bvh_file + joint_positions"),
        ("bvhio", "readAsHierarchy + loadPose"),
    ):
        ref = refs.get(name)
        if isinstance(ref, str):
            print(f"  {name}: {ref}")
        elif ref is not None:
            numpy = refs.get("numpy")
            also = f"; numpy path {ref / numpy:.1f}x" if isinstance(numpy, float) else ""
            rows.append(
                (
                    f"{name} ({call})",
                    ref,
                    f"; ours {ref / t_ours:.1f}x (goal >= {GOALS[name]}x){also}",
                )
            )
    for what, t, note in rows:
        print(f"  {what:42s} {t:8.3f} s {frames / t:10,.0f} frames/s{note}")


GOALS = {"pybvh": 3, "bvhio": 20}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, default=None, help="use only the first N files")
    parser.add_argument(
        "--repeat", type=int, default=3, help="runs of ours and pybvh; the best counts"
    )
    args = parser.parse_args()

    paths = sorted(SHARED.rglob("*.bvh"))[: args.limit]
    if not paths:
        raise SystemExit(f"no BVH files under {SHARED}")
    size = sum(p.stat().st_size for p in paths) / 1e6
    print(f"files: {len(paths)} ({size:.1f} MB) under {SHARED}")
    native = bvh._native
    print(f"compiled kernels: {native.__file__ if native else 'not built (numpy path only)'}")
    ours([paths[0]])  # warm imports
    pybvh_path([paths[0]])
    totals: dict[str, list[float]] = {"frames": [0], "ours": [0.0], "bvhio": [0.0], "numpy": [0.0]}
    for group in sorted({p.parent for p in paths}):
        files = [p for p in paths if p.parent == group]
        refs: dict[str, float | str] = {}
        # Interleaved best-of runs: every side sees the same machine load.
        t_ours, t_py, t_numpy = float("inf"), float("inf"), float("inf")
        for _ in range(args.repeat):
            frames, t = ours(files)
            t_ours = min(t_ours, t)
            if native is not None:
                t_numpy = min(t_numpy, ours_numpy(files)[1])
            got = pybvh_path(files)
            if isinstance(got, str):
                refs["pybvh"] = got
                continue
            assert got[0] == frames, (got[0], frames)
            t_py = min(t_py, got[1])
        if "pybvh" not in refs:
            refs["pybvh"] = t_py
        if native is not None:
            refs["numpy"] = t_numpy
            totals["numpy"][0] += t_numpy
        frames_ref, refs["bvhio"] = bvhio_path(files)
        assert frames == frames_ref, (frames, frames_ref)
        totals["frames"][0] += frames
        totals["ours"][0] += t_ours
        totals["bvhio"][0] += refs["bvhio"]
        report(f"{group.name} ({len(files)} files)", frames, t_ours, refs)
    every: dict[str, float | str] = {"bvhio": totals["bvhio"][0]}
    if native is not None:
        every["numpy"] = totals["numpy"][0]
    report("all", int(totals["frames"][0]), totals["ours"][0], every)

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
