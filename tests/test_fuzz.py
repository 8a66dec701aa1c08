"""Fuzzed input: mutated BVH texts and artifacts read correctly or raise a SkulkError, nothing else.

The BVH base is written here (the built-in humanoid, 4 frames, by mocap.writer), so the test needs
no shared data. Mutations: byte flips, token swaps, truncations, digits replaced (Unicode digits
among them), numbers replaced by huge, non-finite or malformed ones, keywords inserted, line
endings changed. Artifacts: .npy headers and data of a graph's members and the archive's bytes
mutated; a load that succeeds must give what numpy's own reader gives. Hypothesis runs a bounded,
derandomized number of examples with no example database, so the suite stays fast and repeatable.
"""

from __future__ import annotations

import io
import re
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from graph.io import VERSION, load_graph, save_graph
from mocap import quat
from mocap.artifacts import load_npz, save_npz
from mocap.bvh import read_bvh
from mocap.errors import ArtifactError, SkulkError
from mocap.skeleton import Clip
from mocap.synth import humanoid
from mocap.writer import bvh_text

FUZZ = settings(
    max_examples=200,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
UNICODE_DIGITS = ["\u00b2", "\u00b3", "\u0663", "\u06f4", "\uff10", "\u2085", "\u0966"]
NUMBERS = [
    "1e308", "-1e308", "1e400", "9" * 400, "1" + "0" * 5000, "nan", "-inf", "1e-400", "0x10",
    "1_0", "+.5", "1e", "--1", "\u0661\u0662", "1.2.3", "99999999999999999999", "-1", "1e29",
    "3e9", "0", "100000.5",
]  # fmt: skip
SNIPPETS = [
    b"JOINT x\n", b"End Site\n", b"{\n", b"}\n", b"MOTION\n", b"ROOT r\n", b"CHANNELS 0\n",
    b"CHANNELS 3 Xrotation Yrotation Zrotation\n", b"OFFSET 0 0 0\n", b"Frames: 3\n", b"\x00",
    b"\xef\xbb\xbf", b"\xff\xfe", b"\xe2\x80\xa8", b"\xc2\xa0", b"\r", b"\x0b",
]  # fmt: skip


def base_bvh() -> bytes:
    """4 frames of the humanoid turning and rising, in centimeters."""
    sk = humanoid()
    n = 4
    positions = np.broadcast_to(sk.offsets, (n, sk.n_joints, 3)).copy()
    positions[:, 0, 1] += np.linspace(0.0, 0.1, n)
    rotations = quat.identity((n, sk.n_joints))
    rotations[:, 0] = quat.from_angle_y(np.linspace(0.0, 1.0, n))
    clip = Clip(sk, positions, rotations, frame_time=1 / 30, name="fuzz")
    return bvh_text(clip, unit="cm").encode()


BASE = base_bvh()
_TOKEN = re.compile(rb"\S+")
_DIGIT = re.compile(rb"[0-9]")
_NUMBER = re.compile(rb"[+-]?[0-9.]+(?:e[+-]?[0-9]+)?")


def _at(spans: list, fraction: float):
    return spans[min(len(spans) - 1, int(fraction * len(spans)))] if spans else None


def apply(data: bytes, op: tuple) -> bytes:
    """One mutation of `data`; op = (kind, fraction in [0, 1), fraction, choice)."""
    kind, f, g, choice = op
    if kind == "flip" and data:
        i = int(f * len(data))
        return data[:i] + bytes([choice % 256]) + data[i + 1 :]
    if kind == "truncate":
        return data[: int(f * len(data))]
    if kind == "swap":
        toks = [m.span() for m in _TOKEN.finditer(data)]
        a, b = sorted([_at(toks, f), _at(toks, g)]) if toks else (None, None)
        if a is None or a == b:
            return data
        return (
            data[: a[0]] + data[b[0] : b[1]] + data[a[1] : b[0]] + data[a[0] : a[1]] + data[b[1] :]
        )
    if kind == "digit":
        span = _at([m.span() for m in _DIGIT.finditer(data)], f)
        new = (UNICODE_DIGITS + list("0123456789"))[choice % 17].encode()
        return data if span is None else data[: span[0]] + new + data[span[1] :]
    if kind == "number":
        span = _at([m.span() for m in _NUMBER.finditer(data)], f)
        new = NUMBERS[choice % len(NUMBERS)].encode()
        return data if span is None else data[: span[0]] + new + data[span[1] :]
    if kind == "insert":
        i = int(f * (len(data) + 1))
        return data[:i] + SNIPPETS[choice % len(SNIPPETS)] * (1 + choice % 3) + data[i:]
    if kind == "lines":
        return data.replace(b"\n", [b"\r", b"\r\n", b"\n\n"][choice % 3])
    return data


# Most mutations land in the HIERARCHY and the MOTION header, where the parser branches.
_HEAD = BASE.find(b"MOTION") / len(BASE)
fraction = st.one_of(st.floats(0, _HEAD + 0.01), st.floats(0, 0.999))
ops = st.tuples(
    st.sampled_from(["flip", "truncate", "swap", "digit", "number", "insert", "lines"]),
    fraction,
    fraction,
    st.integers(0, 10_000),
)


@pytest.fixture(scope="module")
def folder():
    with tempfile.TemporaryDirectory(prefix="fuzz.") as tmp:
        yield Path(tmp)


def test_the_base_bvh_reads():
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "base.bvh"
        path.write_bytes(BASE)
        clip = read_bvh(path)
    assert clip.n_frames == 4 and clip.skeleton.n_joints == humanoid().n_joints
    np.testing.assert_allclose(clip.skeleton.offsets, humanoid().offsets, atol=1e-6)


@FUZZ
@given(mutations=st.lists(ops, min_size=1, max_size=3))
def test_a_mutated_bvh_reads_or_raises_a_skulk_error(folder, mutations):
    data = BASE
    for op in mutations:
        data = apply(data, op)
    path = folder / "m.bvh"
    path.write_bytes(data)
    try:
        clip = read_bvh(path)
    except SkulkError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(path))
        return
    assert np.isfinite(clip.positions).all() and np.isfinite(clip.rotations).all()
    np.testing.assert_allclose(np.linalg.norm(clip.rotations, axis=-1), 1.0, atol=1e-9)


# --- artifacts ------------------------------------------------------------------------------


def base_graph() -> bytes:
    """Members (file name -> .npy bytes) of the small graph artifact of test_hostile_artifacts."""
    from test_hostile_artifacts import small_graph

    with tempfile.TemporaryDirectory() as tmp:
        path = save_npz(Path(tmp) / "g.npz", "graph", VERSION, small_graph())
        assert load_graph(path).n_nodes == 2
        with zipfile.ZipFile(path) as zf:
            return {i.filename: zf.read(i) for i in zf.infolist()}


MEMBERS = base_graph()
NAMES = sorted(MEMBERS)
HEADER_WORDS = [b"'<f8'", b"'<i8'", b"'|O'", b"'<U4'", b"(10,", b"(1000000000000,", b"(-1,",
                b"True", b"'shape'", b"}", b"(", b"\x00", b"'<f4'", b"'|b1'"]  # fmt: skip
member_ops = st.tuples(
    st.sampled_from(NAMES),
    st.sampled_from(["header", "flip", "truncate", "drop", "extra"]),
    st.floats(0, 0.999),
    st.integers(0, 10_000),
)


def mutate_member(members: dict[str, bytes], op: tuple) -> dict[str, bytes]:
    name, kind, f, choice = op
    out = dict(members)
    if name not in out:  # dropped by an earlier mutation
        return out
    data = out[name]
    if kind == "header":  # a word of the header replaced: dtype, shape, order
        head_end = data.find(b"\n") + 1
        words = list(re.finditer(rb"'[^']*'|\([^)]*\)?|True|False|[{}]", data[:head_end]))
        if words:
            w = words[min(len(words) - 1, int(f * len(words)))]
            new = HEADER_WORDS[choice % len(HEADER_WORDS)]
            data = data[: w.start()] + new + data[w.end() :]
    elif kind == "flip" and data:
        i = int(f * len(data))
        data = data[:i] + bytes([choice % 256]) + data[i + 1 :]
    elif kind == "truncate":
        data = data[: int(f * len(data))]
    elif kind == "drop":
        del out[name]
        return out
    else:
        out[f"extra{choice % 3}.npy"] = data
    out[name] = data
    return out


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


@FUZZ
@given(
    mutations=st.lists(member_ops, min_size=1, max_size=3),
    raw_flips=st.lists(st.tuples(st.floats(0, 0.999), st.integers(0, 255)), max_size=2),
)
def test_a_mutated_artifact_loads_correctly_or_raises_an_artifact_error(
    folder, mutations, raw_flips
):
    members = MEMBERS
    for op in mutations:
        members = mutate_member(members, op)
    data = bytearray(_zip(members))
    for f, byte in raw_flips:  # the archive's own bytes: directory, sizes, compressed data
        data[int(f * len(data))] = byte
    path = folder / "g.npz"
    path.write_bytes(bytes(data))
    try:
        d = load_npz(path, "graph", VERSION)
    except ArtifactError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(f"{path}: ")
    else:
        # An independent reader of the same file agrees on every member read.
        with np.load(path, allow_pickle=False) as z:
            for name, a in d.items():
                np.testing.assert_array_equal(a, z[name])
                assert a.dtype == z[name].dtype
    try:
        g = load_graph(path)
    except ArtifactError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(f"{path}: ")
        return
    save_graph(folder / "again.npz", g)  # a loaded graph is one the writer accepts


SCENE_TOML = Path(__file__).resolve().parents[1] / "control" / "world" / "scenes" / "hide.toml"
SCENE_TOKENS = [
    "1e300", "-1e300", "nan", "inf", "[", "]", "[[", "{", "}", '"x"', "true", "-1", "0", "1e9",
    "[[crates]]", "[[enemies]]", "[agent]", "=", ",", "\n", "\x00", "\u00b2", "[" * 400,
]  # fmt: skip


@FUZZ
@given(
    cuts=st.lists(
        st.tuples(st.integers(0, 4000), st.integers(0, 40), st.sampled_from(SCENE_TOKENS)),
        min_size=1,
        max_size=6,
    )
)
def test_mutated_scene_files_load_or_raise_a_config_error(cuts):
    from control.world.scenes import load_scene
    from mocap.errors import ConfigError

    text = SCENE_TOML.read_text()
    for at, width, token in cuts:  # replace `width` characters at `at` by a token
        at = at % (len(text) + 1)
        text = text[:at] + token + text[at + width :]
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "mutant.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            scene = load_scene(path)
        except ConfigError as exc:
            assert "\n" not in str(exc) and len(str(exc)) < 400
            return
    # A scene that loads is one the world can be asked about at any time.
    snap = scene.world.at(0.0)
    assert np.isfinite(snap.crates.centers).all() and np.isfinite(scene.start).all()
