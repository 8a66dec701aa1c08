"""Motion graph benchmark: distance-stage throughput against this machine's float32 GEMM rate and
against a direct per-pair implementation, build-graph time on the 154 Bandai Namco clips, and peak
memory of the distance stage at 25k and 100k frames (clips repeated), each in a fresh process.

    /work/venv/bin/python benchmarks/graph.py [--quick]

--quick scans only the first tenth of the rows at 100k frames (memory peaks in the first block,
so the peak is the same; the time is not reported then).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

# This file is named graph.py: keep its folder off the path so `import graph` finds the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

REPO = Path(__file__).resolve().parents[1]
BANDAI = REPO.parent / "shared" / "mocap" / "bandai-namco"


def gemm_rate(m: int, k: int, n: int, repeats: int = 5) -> float:
    """Best float32 GEMM rate (flop/s) of (m x k) @ (k x n) on this machine, now."""
    rng = np.random.default_rng(0)
    a = rng.random((m, k), dtype=np.float32)
    b = rng.random((n, k), dtype=np.float32)
    a @ b.T
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        a @ b.T
        best = min(best, time.perf_counter() - t)
    return 2.0 * m * k * n / best


def load_windows(repeat_to: int | None = None):
    from graph.build import prepare, window_frames
    from graph.distance import default_weights, make_windows
    from mocap.bvh import read_bvh

    clips = [read_bvh(p) for p in sorted(BANDAI.glob("*.bvh"))]
    baked, _ = prepare(clips)
    world = [c.world()[1] for c in baked]
    if repeat_to:
        total = sum(len(w) for w in world)
        world = world * int(np.ceil(repeat_to / total))
        out, n = [], 0
        for w in world:
            if n >= repeat_to:
                break
            out.append(w[: repeat_to - n])
            n += len(out[-1])
        world = out
    k = window_frames(30.0)
    w = default_weights(baked[0].skeleton)
    return make_windows(world, k, w, pad=2), world, w, k


def stage_flops(win) -> float:
    """GEMM flops the scan performs: upper triangle (with 2-window halos) of both GEMMs."""
    n = win.n
    kk = win.y.shape[1]
    pairs = n * (n + 1) / 2
    return pairs * 2.0 * (2 * (2 * kk) + (kk + 2))


def memory_child(frames: int, quick: bool) -> None:
    """Run the distance stage at `frames` frames and print JSON with peak memory figures."""
    import resource
    import tracemalloc

    from graph.build import scan

    win, world, _, _ = load_windows(frames)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    t = time.perf_counter()
    if quick:
        # Only the first tenth of the row blocks: the working set is the same for every block.
        m, _, _ = scan(win, len(world), progress=lambda s: list(s)[: max(1, len(s) // 10)])
    else:
        m, _, _ = scan(win, len(world))
    dt = time.perf_counter() - t
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    inputs = sum(w.nbytes for w in world) + win.xz.nbytes + win.y.nbytes
    print(
        json.dumps(
            {
                "frames": int(sum(len(w) for w in world)),
                "windows": int(win.n),
                "seconds": dt,
                "traced_peak_mb": peak / 1e6,
                "rss_peak_mb": rss / 1e3,
                "rss_before_scan_mb": base / 1e3,
                "inputs_mb": inputs / 1e6,
                "minima": int(len(m.src)),
                "nxn_float32_mb": 4.0 * win.n**2 / 1e6,
                "minima_mb": 24.0 * len(m.src) / 1e6,
            }
        )
    )


def direct_pairs(world, w, k, pairs) -> float:
    """Seconds per pair of the direct implementation (gather the two windows, closed form)."""
    from graph.distance import pair_distance_direct

    starts = np.concatenate([[0], np.cumsum([len(c) - k + 1 for c in world])])
    clip_of = np.repeat(np.arange(len(world)), [len(c) - k + 1 for c in world])
    t = time.perf_counter()
    for a, b in pairs:
        ca, cb = clip_of[a], clip_of[b]
        sa, sb = a - starts[ca], b - starts[cb]
        pair_distance_direct(world[ca][sa : sa + k], world[cb][sb : sb + k], w)
    return (time.perf_counter() - t) / len(pairs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        memory_child(args.child, args.quick)
        return

    from graph.build import scan

    print("motion graph benchmark (Bandai Namco, 154 clips)\n")
    win, world, w, k = load_windows()
    n = win.n
    kk = win.y.shape[1]
    # GEMM reference in the shapes the scan uses (row block x features x column chunk), and big.
    peak_tile = gemm_rate(2 * 1024, 2 * kk, 4096)
    peak_big = gemm_rate(2048, 2 * kk, n)
    peak = max(peak_tile, peak_big)
    t = time.perf_counter()
    m, _, _ = scan(win, len(world))
    dt = time.perf_counter() - t
    flops = stage_flops(win)
    rate = flops / dt
    print(
        f"float32 GEMM rate now: {peak / 1e9:.1f} GFLOP/s (tile shape {peak_tile / 1e9:.1f}, "
        f"large {peak_big / 1e9:.1f})"
    )
    print(
        f"distance stage: {n} windows (k={k}, {kk // k} joints), {n * n / 1e6:.0f} M pairs "
        f"(symmetric half computed), {len(m.src)} minima, {dt:.2f} s"
    )
    print(
        f"  GEMM work {flops / 1e12:.2f} TFLOP -> {rate / 1e9:.1f} GFLOP/s = "
        f"{rate / peak:.2f} of the GEMM rate above"
    )
    # The machine is shared: time the stage on a slice with the GEMM timed right before and
    # after it, several times, so both rates see the same load.
    from graph.distance import Windows

    cut = min(8000, n)
    sub = Windows(
        win.xz[:cut],
        win.y[:cut],
        win.norm[:cut],
        win.clip[:cut],
        win.start[:cut],
        win.k,
        win.total_weight,
    )
    ratios = []
    for _ in range(5):
        g0 = gemm_rate(2 * 1024, 2 * kk, 4096, repeats=3)
        t = time.perf_counter()
        scan(sub, len(world))
        st = time.perf_counter() - t
        g1 = gemm_rate(2 * 1024, 2 * kk, 4096, repeats=3)
        ratios.append(stage_flops(sub) / st / ((g0 + g1) / 2))
    print(
        f"  interleaved with GEMM timings ({cut}-window slice, 5 runs): median "
        f"{np.median(ratios):.2f} of the GEMM rate (min {min(ratios):.2f}, max "
        f"{max(ratios):.2f}) (goal >= 0.3)"
    )

    rng = np.random.default_rng(0)
    valid = np.flatnonzero(win.clip >= 0)
    ws = [x for x in world]
    pairs = rng.choice(len(valid), size=(3000, 2))
    per_direct = direct_pairs(ws, w, k, pairs)
    per_blocked = dt / (n * n)
    print(
        f"direct per-pair implementation: {per_direct * 1e6:.1f} us/pair; blocked scan "
        f"{per_blocked * 1e9:.2f} ns/pair (all N^2 pairs answered) -> "
        f"{per_direct / per_blocked:,.0f}x faster (goal >= 100x)"
    )

    t = time.perf_counter()
    out = Path("/tmp") / f"skulk-bench-graph-{int(time.time())}.npz"
    r = subprocess.run(
        [sys.executable, "-m", "pipeline", "build-graph", str(BANDAI), "-o", str(out)],
        capture_output=True,
        text=True,
    )
    bt = time.perf_counter() - t
    out.unlink(missing_ok=True)
    line = next((ln for ln in r.stdout.splitlines() if "built in" in ln), "")
    print(
        f"`pipeline build-graph` on 154 clips (23.6k frames), whole command incl. reading and "
        f"writing: {bt:.1f} s (exit {r.returncode}; {line.strip()}) (goal < 60 s)"
    )

    print("\npeak memory of the distance stage, fresh process each (clips repeated):")
    rows = []
    for frames in (25_000, 100_000):
        cmd = [sys.executable, __file__, "--child", str(frames)] + (
            ["--quick"] if args.quick else []
        )
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode:
            print(res.stderr[-2000:])
            continue
        rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
    for d in rows:
        time_txt = "" if args.quick and d["frames"] > 50_000 else f", {d['seconds']:.1f} s"
        print(
            f"  {d['frames']:>7} frames ({d['windows']} windows): numpy peak during scan "
            f"{d['traced_peak_mb']:.0f} MB, process RSS peak {d['rss_peak_mb']:.0f} MB "
            f"(inputs {d['inputs_mb']:.0f} MB; an N x N float32 matrix would be "
            f"{d['nxn_float32_mb']:,.0f} MB){time_txt}"
        )
    if len(rows) == 2:
        a, b = rows
        wa = a["traced_peak_mb"] - a["minima_mb"]
        wb = b["traced_peak_mb"] - b["minima_mb"]
        print(
            f"  4x the frames -> scan memory besides its output x{wb / wa:.2f} ({wa:.0f} -> "
            f"{wb:.0f} MB; an N x N array would grow x16). Repeated clips match themselves, so "
            f"the minima (the output) grow ~x16."
        )


if __name__ == "__main__":
    main()
