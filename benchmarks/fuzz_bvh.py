"""Fuzz campaign: mutants of the real BVH files through the reader, counting tracebacks and hangs.

    /work/venv/bin/python benchmarks/fuzz_bvh.py [--mutants N] [--seed S] [--timeout SECONDS]

Each mutant is one of the real files of ../shared/mocap/ (its motion cut to --frames rows with
Frames: updated, so that thousands run in minutes; one in 20 keeps every row) with 1-3 random
mutations: bytes or bits flipped, tokens swapped, deleted or repeated, the file truncated, digits
replaced by other ASCII or Unicode digits, numbers by huge, tiny, non-finite, long or malformed
ones, keywords and lines inserted, deleted or repeated, line endings changed, stray bytes (NUL,
BOM, invalid UTF-8, Unicode blanks) inserted, the Frames: and Frame Time: values replaced, counts
spelled with Unicode digits, and one OFFSET multiplied by 10^k.
Each mutant is read in this process as `pipeline ingest` reads a file: mocap.bvh.read_bvh, then
mocap.resample.resample_problem and resample to 30 fps. It must return a clip or raise a
SkulkError: any other exception is a traceback; a read still running after --timeout seconds
(a SIGALRM interrupts it) is a hang; a SkulkError saying "out of memory" (the address space is
capped at --memory GiB) counts as a memory failure. Prints the counts, the outcome of each
mutation kind, the reads whose figure is no human's size (0.5-20 m from foot to opposite hand:
not a failure, a hint of units fooled) and the first example of every failure; exits 1 when
there was any failure.
"""

from __future__ import annotations

import argparse
import random
import re
import resource
import signal
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "mocap"

UNICODE_DIGITS = [
    "\u00b2",
    "\u00b3",
    "\u0663",
    "\u06f4",
    "\uff10",
    "\u2085",
    "\u0966",
    "\U0001d7d9",
]
NUMBERS = [
    "1e308",
    "-1e308",
    "1e400",
    "-1e400",
    "9" * 400,
    "1" + "0" * 5000,
    "0",
    "-0",
    "nan",
    "inf",
    "-inf",
    "Infinity",
    "1e-400",
    "0x10",
    "1_000",
    "+.5",
    "1e",
    "--1",
    "\u0661\u0662",
    "1.2.3",
    "99999999999999999999",
    "4294967297",
    "-1",
    "1e5",
    "100000.5",
    "3e9",
    "1e29",
    "0.0001",
]
INSERTS = [
    b"JOINT x\n",
    b"End Site\n",
    b"{\n",
    b"}\n",
    b"MOTION\n",
    b"ROOT r\n",
    b"HIERARCHY\n",
    b"CHANNELS 3 Xrotation Yrotation Zrotation\n",
    b"CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation\n",
    b"OFFSET 0 0 0\n",
    b"Frames: 3\n",
    b"Frame Time: 0.01\n",
    b"CHANNELS 0\n",
    b"JOINT\n",
    b"End\n",
]
JUNK = [
    b"\x00",
    b"\xef\xbb\xbf",
    b"\xff\xfe",
    b"\xe2\x80\xa8",
    b"\xc2\xa0",
    b"\x0b",
    b"\x1c",
    b"\r",
    b"\x85",
    b"\xc3",
    b"\t\t",
    b"#",
    b"\xf0\x9f\x98\x80",
]
FRAME_COUNTS = ["0", "-1", "1", "2", "999999999999", "9" * 30, "\u0663", "3.5", "", "1e3"]
FRAME_TIMES = [
    "0",
    "-0.01",
    "1e-300",
    "1e300",
    "nan",
    "1.0",
    "10",
    "0,033",
    "",
    "0.00001",
    "1e-4",
    "\u0660.033",
]
_TOKEN = re.compile(rb"\S+")


def cut_motion(data: bytes, frames: int) -> bytes:
    """`data` with only its first `frames` motion rows, Frames: updated."""
    m = re.search(rb"^Frames:[ \t]*(\d+)[ \t]*\r?$", data, re.MULTILINE)
    if m is None:
        return data
    head = data[: m.start()]
    rest = data[m.end() :].split(b"\n")
    # rest[0] is the end of the Frames line, rest[1] Frame Time, then rows.
    rows = [r for r in rest[2:] if r.strip()][:frames]
    return b"\n".join([head + b"Frames: %d" % len(rows), rest[1], *rows]) + b"\n"


def region(data: bytes, rng: random.Random) -> tuple[int, int]:
    """A byte range to mutate: mostly the HIERARCHY and MOTION header, sometimes anywhere."""
    motion = data.find(b"MOTION")
    head_end = len(data) if motion < 0 else min(len(data), motion + 64)
    r = rng.random()
    if r < 0.6:
        return 0, max(1, head_end)
    if r < 0.8 and motion >= 0:
        return motion, min(len(data), motion + 200)
    return 0, max(1, len(data))


def tokens_in(data: bytes, lo: int, hi: int) -> list[tuple[int, int]]:
    return [m.span() for m in _TOKEN.finditer(data, lo, min(hi, lo + 200_000))]


def flip_bytes(d: bytes, rng: random.Random) -> bytes:
    b = bytearray(d)
    lo, hi = region(d, rng)
    for _ in range(rng.randint(1, 8)):
        if b:
            b[rng.randrange(lo, min(hi, len(b)))] = rng.randrange(256)
    return bytes(b)


def flip_bits(d: bytes, rng: random.Random) -> bytes:
    b = bytearray(d)
    lo, hi = region(d, rng)
    for _ in range(rng.randint(1, 8)):
        if b:
            b[rng.randrange(lo, min(hi, len(b)))] ^= 1 << rng.randrange(8)
    return bytes(b)


def truncate(d: bytes, rng: random.Random) -> bytes:
    return d[: rng.randrange(len(d) + 1)]


def _token_op(d: bytes, rng: random.Random, op: str) -> bytes:
    toks = tokens_in(d, *region(d, rng))
    if len(toks) < 2:
        return d
    a, b = sorted(rng.sample(toks, 2))
    if op == "swap":
        return d[: a[0]] + d[b[0] : b[1]] + d[a[1] : b[0]] + d[a[0] : a[1]] + d[b[1] :]
    if op == "delete":
        return d[: a[0]] + d[a[1] :]
    return d[: a[1]] + b" " + d[a[0] : a[1]] * rng.randint(1, 3) + d[a[1] :]


def swap_tokens(d: bytes, rng: random.Random) -> bytes:
    return _token_op(d, rng, "swap")


def delete_token(d: bytes, rng: random.Random) -> bytes:
    return _token_op(d, rng, "delete")


def repeat_token(d: bytes, rng: random.Random) -> bytes:
    return _token_op(d, rng, "repeat")


def replace_digit(d: bytes, rng: random.Random) -> bytes:
    lo, hi = region(d, rng)
    digits = [m.start() for m in re.finditer(rb"[0-9]", d[lo : min(hi, lo + 200_000)])]
    if not digits:
        return d
    at = lo + rng.choice(digits)
    new = rng.choice(UNICODE_DIGITS + list("0123456789")).encode()
    return d[:at] + new + d[at + 1 :]


def replace_number(d: bytes, rng: random.Random) -> bytes:
    lo, hi = region(d, rng)
    nums = [m.span() for m in re.finditer(rb"[+-]?[0-9.]+(?:e[+-]?[0-9]+)?", d[lo:hi])]
    if not nums:
        return d
    a, b = rng.choice(nums)
    return d[: lo + a] + rng.choice(NUMBERS).encode() + d[lo + b :]


def insert_keyword(d: bytes, rng: random.Random) -> bytes:
    lo, hi = region(d, rng)
    at = rng.randrange(lo, min(hi, len(d)) + 1)
    return d[:at] + rng.choice(INSERTS) * rng.choice([1, 1, 2, 50]) + d[at:]


def line_op(d: bytes, rng: random.Random) -> bytes:
    lines = d.split(b"\n")
    motion = next((i for i, x in enumerate(lines) if x.strip() == b"MOTION"), len(lines))
    i = rng.randrange(0, max(1, min(len(lines), motion + 4)))
    op = rng.choice(["delete", "repeat", "swap", "blank"])
    if op == "delete":
        del lines[i]
    elif op == "repeat":
        lines[i:i] = [lines[i]] * rng.choice([1, 2, 1000])
    elif op == "swap":
        j = rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
    else:
        lines[i:i] = [b"   "] * rng.randint(1, 20)
    return b"\n".join(lines)


def line_endings(d: bytes, rng: random.Random) -> bytes:
    op = rng.choice(["cr", "crlf", "some-cr", "mixed"])
    if op == "cr":
        return d.replace(b"\n", b"\r")
    if op == "crlf":
        return d.replace(b"\n", b"\r\n")
    lines = d.split(b"\n")
    ends = [
        b"\r" if (op == "some-cr" and rng.random() < 0.3) else rng.choice([b"\n", b"\r\n"])
        for _ in lines
    ]
    return b"".join(x + e for x, e in zip(lines, ends, strict=True))


def insert_junk(d: bytes, rng: random.Random) -> bytes:
    lo, hi = region(d, rng)
    at = rng.randrange(lo, min(hi, len(d)) + 1)
    return d[:at] + rng.choice(JUNK) + d[at:]


def frames_value(d: bytes, rng: random.Random) -> bytes:
    new = b"Frames: " + rng.choice(FRAME_COUNTS).encode()
    return re.sub(rb"Frames:[^\r\n]*", lambda m: new, d, count=1)


def frame_time_value(d: bytes, rng: random.Random) -> bytes:
    new = b"Frame Time: " + rng.choice(FRAME_TIMES).encode()
    return re.sub(rb"Frame Time:[^\r\n]*", lambda m: new, d, count=1)


def count_digits(d: bytes, rng: random.Random) -> bytes:
    """A CHANNELS count or the Frames: count spelled with other (often Unicode) digits."""
    spans = [m.span(1) for m in re.finditer(rb"(?:CHANNELS|Frames:)[ \t]+([0-9]+)", d)]
    if not spans:
        return d
    a, b = rng.choice(spans)
    new = "".join(rng.choice(UNICODE_DIGITS + list("0123456789")) for _ in range(b - a))
    return d[:a] + new.encode() + d[b:]


def scale_offset(d: bytes, rng: random.Random) -> bytes:
    """One OFFSET (of a joint or End Site) multiplied by 10^k: one outlandish bone."""
    spans = [m.span() for m in re.finditer(rb"OFFSET[ \t]+([^\r\n]*)", d)]
    if not spans:
        return d
    a, b = rng.choice(spans)
    k = rng.choice([2, 3, 5, 8, 29, 300, 400])

    def times(x: bytes) -> bytes:  # x * 10^k, as text past the float range for k >= 300
        try:
            return f"{float(x) * 10.0**k:g}".encode() if k < 300 else b"%se%d" % (x, k)
        except ValueError:  # not a number (an earlier mutation): left as it is
            return x

    words = d[a:b].split()
    return d[:a] + b" ".join([words[0]] + [times(x) for x in words[1:]]) + d[b:]


def repeat_joint(d: bytes, rng: random.Random) -> bytes:
    """A JOINT block (to the next JOINT) repeated: more joints, duplicate names, deep nesting."""
    starts = [m.start() for m in re.finditer(rb"JOINT", d[: max(1, d.find(b"MOTION"))])]
    if len(starts) < 2:
        return d
    i = rng.randrange(len(starts) - 1)
    block = d[starts[i] : starts[i + 1]]
    return d[: starts[i]] + block * rng.choice([2, 5, 200]) + d[starts[i] :]


MUTATIONS: list[Callable[[bytes, random.Random], bytes]] = [
    flip_bytes,
    flip_bits,
    truncate,
    swap_tokens,
    delete_token,
    repeat_token,
    replace_digit,
    replace_number,
    insert_keyword,
    line_op,
    line_endings,
    insert_junk,
    frames_value,
    frame_time_value,
    repeat_joint,
    count_digits,
    scale_offset,
]


class _Hang(BaseException):
    """Raised by SIGALRM inside a read that ran past the timeout."""


def _alarm(signum, frame):
    raise _Hang


def read_like_ingest(path: Path) -> float:
    """The longest path through the clip's skeleton in meters (mocap.units), once read and
    resampled as `pipeline ingest` does."""
    from mocap.bvh import read_bvh
    from mocap.errors import BVHError
    from mocap.resample import resample, resample_problem
    from mocap.units import skeleton_size

    clip = read_bvh(path)
    problem = resample_problem(clip, 30.0)
    if problem is not None:
        raise BVHError(str(path), problem)
    resample(clip, 30.0)
    return skeleton_size(clip.skeleton)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--mutants", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds a read may take")
    parser.add_argument("--frames", type=int, default=60, help="motion rows kept per base file")
    parser.add_argument("--memory", type=float, default=6.0, help="address space cap, GiB")
    args = parser.parse_args(argv)
    from mocap.errors import SkulkError

    files = sorted(SHARED.glob("*/*.bvh"))
    if not files:
        print(f"no BVH files under {SHARED}", file=sys.stderr)
        return 2
    cap = int(args.memory * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    signal.signal(signal.SIGALRM, _alarm)
    rng = random.Random(args.seed)
    whole = [f.read_bytes() for f in files]
    cut = [cut_motion(b, args.frames) for b in whole]
    outcome: Counter[str] = Counter()
    per_kind: dict[str, Counter[str]] = {m.__name__: Counter() for m in MUTATIONS}
    examples: dict[str, str] = {}
    slowest = (0.0, "")
    odd = 0
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="fuzz_bvh.") as tmp:
        for i in range(args.mutants):
            k = rng.randrange(len(files))
            data = whole[k] if rng.random() < 0.05 else cut[k]
            applied = rng.choices(MUTATIONS, k=rng.randint(1, 3))
            for mutate in applied:
                data = mutate(data, rng)
            path = Path(tmp) / f"m{i:05d}.bvh"
            path.write_bytes(data)
            t0 = time.perf_counter()
            signal.setitimer(signal.ITIMER_REAL, args.timeout)
            try:
                size = read_like_ingest(path)
                result = "read"
                if not 0.5 <= size <= 20.0:  # meters, foot to opposite hand: no human figure
                    odd += 1
                    if "odd size" not in examples:
                        keep = Path(tempfile.gettempdir()) / f"fuzz_bvh_odd_{i:05d}.bvh"
                        keep.write_bytes(data)
                        names = [m.__name__ for m in applied]
                        examples["odd size"] = f"{files[k].name} + {names} ({keep}): {size:.3g} m"
            except _Hang:
                result = "hang"
            except SkulkError as exc:
                result = "memory" if "out of memory" in str(exc) else "refused"
            except BaseException:  # noqa: BLE001 (what the campaign counts)
                result = "traceback"
                detail = traceback.format_exc(limit=-3)
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
            took = time.perf_counter() - t0
            if took > slowest[0]:
                slowest = (took, f"{files[k].name} + {[m.__name__ for m in applied]}")
            outcome[result] += 1
            for m in applied:
                per_kind[m.__name__][result] += 1
            if result in ("traceback", "hang", "memory") and result not in examples:
                keep = Path(tempfile.gettempdir()) / f"fuzz_bvh_{result}_{i:05d}.bvh"
                keep.write_bytes(data)
                what = detail if result == "traceback" else result
                examples[result] = (
                    f"{files[k].name} + {[m.__name__ for m in applied]} ({keep}):\n{what}"
                )
            path.unlink()
    elapsed = time.perf_counter() - t_start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(
        f"{args.mutants} mutants of {len(files)} files in {elapsed:.0f} s (seed {args.seed}); "
        f"peak RSS {peak:.2f} GiB; slowest read {slowest[0]:.2f} s ({slowest[1]})"
    )
    for name in ("read", "refused", "traceback", "hang", "memory"):
        print(f"  {name:9s} {outcome[name]}")
    print(f"  (of the reads, {odd} with a figure size outside 0.5-20 m)")
    print("per mutation kind (read / refused / traceback / hang / memory):")
    for name, c in per_kind.items():
        counts = " / ".join(str(c[r]) for r in ("read", "refused", "traceback", "hang", "memory"))
        print(f"  {name:16s} {counts}")
    for result, text in examples.items():
        print(f"first {result}: {text}")
    return 1 if outcome["traceback"] or outcome["hang"] or outcome["memory"] else 0


if __name__ == "__main__":
    sys.exit(main())
