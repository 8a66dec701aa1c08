"""The BVH reader's compiled kernels (mocap._native) against Python's float() and the reader's
numpy path: the same bits for every motion value and quaternion, the same error for every bad
file, on hand-picked numbers, random decimals, the malformed corpus, fuzzed files and the real
clips."""

from __future__ import annotations

import contextlib
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_bvh_read import BAD_DIR
from test_fuzz import BASE, FUZZ, apply, ops

from mocap import bvh, quat
from mocap.errors import BVHError

NATIVE = bvh._native
pytestmark = pytest.mark.skipif(
    NATIVE is None, reason="mocap._native is not built (pip install -e . builds it)"
)

# Clinger's fast path and its edges, the slow path, signed zeros, subnormals, the largest double.
NUMBERS = [
    "0", "-0", "+0", "0.0", "-0.000", ".5", "5.", "-.5e1", "+3", "1E-5", "1e+5", "007", "0.1",
    "0.30000000000000004", "3.88251e-19", "1e22", "1e23", "-1e-22", "1e-23", "9007199254740992",
    "9007199254740993", "9007199254740993e-5", "1234567890123456789", "12345678901234567890",
    "0.000000000000000000001234", "123456789012345678901234567890", "4.9e-324",
    "2.4703282292062327e-324", "2.2250738585072011e-308", "1.7976931348623157e308", "1e-400",
    "0e999999999", "1e0000000000000000000001", "179.999999", "-90.000001", "1" + "0" * 300,
    "0." + "0" * 200 + "1", "1" * 30 + "." + "2" * 30,
]  # fmt: skip
# Rows the exact pass refuses; each line is one row of 2 numbers.
BAD_ROWS = [
    "1 e5", "1e 5", "1e+ 5", ". 1", "- 1", "1.2.3 4", "1-2 3", "nan 1", "1 inf", "1e400 0",
    "0x10 1", "1,5 2", "1_0 2", "1\x002 3", "1 2 3", "1", "1 2#", "\u0661 2", "1\xa02 3",
]  # fmt: skip


def parse(text: bytes, n_frames: int, n_channels: int) -> np.ndarray | None:
    out = np.empty((n_frames, n_channels))
    return out if NATIVE.parse_rows(text, 0, out, n_channels) else None


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(
        np.ascontiguousarray(a, dtype=np.float64).view(np.int64),
        np.ascontiguousarray(b, dtype=np.float64).view(np.int64),
    )


def test_numbers_parse_to_the_bits_float_gives():
    got = parse(" ".join(NUMBERS).encode(), 1, len(NUMBERS))
    assert got is not None
    assert same_bits(got[0], np.array([float(t) for t in NUMBERS]))


def test_random_decimals_parse_to_the_bits_float_gives():
    rng = np.random.default_rng(0)
    x = (rng.standard_normal(4000) * 10.0 ** rng.integers(-30, 30, 4000)).tolist()
    digits = rng.integers(1, 10**15, 2000).tolist()
    tokens = (
        [repr(v) for v in x]
        + [f"{v:.6f}" for v in x]
        + [f"{v:e}" for v in x]
        + [f"{d}e{e}" for d, e in zip(digits, rng.integers(-40, 40, 2000), strict=True)]
        + [f"-0.{d:015d}" for d in digits]
    )
    got = parse(("\n".join(tokens) + "\n").encode(), len(tokens), 1)
    assert got is not None
    assert same_bits(got[:, 0], np.array([float(t) for t in tokens]))


def test_rows_blank_lines_and_line_ends():
    text = b"\n  \t\n1 2\r\n\x0b\f\n-3\t\t4 \n\n\r\n5 6"  # blank lines anywhere, no final newline
    np.testing.assert_array_equal(parse(text, 3, 2), [[1, 2], [-3, 4], [5, 6]])
    assert parse(text, 2, 2) is None  # more rows than frames
    assert parse(text, 4, 2) is None  # fewer
    assert parse(text, 3, 3) is None  # rows of 2 numbers, not 3


@pytest.mark.parametrize("row", BAD_ROWS)
def test_rows_the_exact_pass_refuses_are_refused(row):
    assert parse(f"1 2\n{row}\n".encode(), 2, 2) is None


@contextlib.contextmanager
def numpy_only():
    """The reader without its compiled kernels (np.loadtxt and numpy's conversion)."""
    bvh._native = None
    try:
        yield
    finally:
        bvh._native = NATIVE


def outcome(path: Path):
    """read_bvh's clip arrays, or its error message."""
    try:
        clip = bvh.read_bvh(path)
    except BVHError as exc:
        return str(exc)
    return clip.positions, clip.rotations, clip.skeleton.offsets


def assert_same(path: Path) -> None:
    fast = outcome(path)
    with numpy_only():
        slow = outcome(path)
    if isinstance(fast, str) or isinstance(slow, str):
        assert fast == slow
    else:
        assert all(same_bits(a, b) for a, b in zip(fast, slow, strict=True))


@pytest.mark.parametrize("path", sorted(BAD_DIR.glob("*.bvh")), ids=lambda p: p.name)
def test_malformed_files_give_the_same_errors(path):
    assert_same(path)


@FUZZ
@given(mutations=st.lists(ops, min_size=1, max_size=3))
def test_fuzzed_files_give_the_same_clips_or_errors(mutations):
    data = BASE
    for op in mutations:
        data = apply(data, op)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.bvh"
        path.write_bytes(data)
        assert_same(path)


def test_real_clips_read_to_the_same_bits(cmu_dir, bandai_dir):
    paths = sorted(cmu_dir.glob("*.bvh")) + sorted(bandai_dir.glob("*.bvh"))[::8]
    assert len(paths) > 12
    for path in paths:
        fast = outcome(path)
        assert not isinstance(fast, str), fast
        assert_same(path)


def test_euler_kernel_matches_numpy_for_every_order():
    rng = np.random.default_rng(1)
    values = rng.uniform(-720.0, 720.0, (700, 9))  # more frames than one numpy block
    for order in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"):
        fast, slow = np.empty((700, 3, 4)), np.empty((700, 3, 4))
        NATIVE.euler_quats(values, 9, np.arange(9), order, bvh._HALF_DEGREE, fast)
        bvh._euler_degrees_numpy(values, slice(0, 9), order, slow)
        assert same_bits(fast, slow), order
        # And against the product of the three axis rotations.
        expect = quat.from_euler(np.radians(values.reshape(700, 3, 3)), order)
        np.testing.assert_allclose(fast, expect, atol=1e-14)
