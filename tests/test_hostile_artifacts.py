"""Hostile `.npz` artifacts: an ArtifactError naming the file (and the member, field or bound)
before anything large is allocated or decompressed, or a correct load.

The archives are made here: members whose .npy headers declare a trillion elements, zip entries
declaring gigabytes, object dtypes, and graphs whose scalars, integer arrays and adjacency are
out of bounds or inconsistent.
"""

from __future__ import annotations

import io
import struct
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from graph.io import MAX_FPS, MAX_SPEED, VERSION, load_graph, save_graph
from mocap import artifacts
from mocap.artifacts import load_npz, save_npz, stored_kind
from mocap.errors import ArtifactError
from mocap.motions import load_motions, save_motions


def npy(descr, shape, fortran: bool = False, data: bytes = b"", version=(1, 0)) -> bytes:
    """An .npy stream: a header declaring (descr, shape) followed by `data` (any length)."""
    fh = io.BytesIO()
    header = {"descr": descr, "fortran_order": fortran, "shape": shape}
    if version == (1, 0):
        np.lib.format.write_array_header_1_0(fh, header)
    elif version == (2, 0):
        np.lib.format.write_array_header_2_0(fh, header)
    else:  # a version numpy has but this loader does not read
        text = repr(header).encode() + b"\n"
        fh.write(b"\x93NUMPY" + bytes(version) + struct.pack("<I", len(text)) + text)
    return fh.getvalue() + data


def add_member(path: Path, name: str, payload: bytes, method: int = zipfile.ZIP_DEFLATED) -> Path:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Duplicate name": wanted where a test adds one
        with zipfile.ZipFile(path, "a", compression=method) as zf:
            zf.writestr(name, payload)
    return path


def refused(exc_info, path: Path, *words: str) -> str:
    msg = str(exc_info.value)
    assert "\n" not in msg and msg.startswith(f"{path}: "), msg
    for w in words:
        assert w in msg, msg
    return msg


def thing(tmp_path: Path, **arrays) -> Path:
    """A generic artifact of kind "thing", version 1."""
    return save_npz(tmp_path / "thing.npz", "thing", 1, arrays or {"a": np.arange(3)})


# --- 4. The loader reads headers first ------------------------------------------------------


def test_an_extra_member_declaring_a_trillion_elements(tmp_path):
    path = add_member(thing(tmp_path), "extra.npy", npy("<f8", (10**12,)))
    assert path.stat().st_size < 1000
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1, required=("a",), optional=())
    refused(e, path, "thing artifact has unknown members extra")
    # A loader that reads every member checks the header against the member's size first.
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1)
    refused(e, path, "member 'extra' declares (1000000000000,) of float64 (8000000000000 bytes)")


def test_a_known_member_declaring_more_than_it_holds(tmp_path):
    path = tmp_path / "m.npz"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("__kind__.npy", npy("<U5", (), data="thing".encode("utf-32-le")))
        zf.writestr("__format_version__.npy", npy("<i8", (), data=struct.pack("<q", 1)))
        zf.writestr("a.npy", npy("<i8", (3, 10**9), data=b"\0" * 24))
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1, required=("a",), optional=())
    refused(e, path, "member 'a' declares (3, 1000000000) of int64", "but holds 24 bytes")


def _declare_size(path: Path, member: str, size: int) -> None:
    """Make the zip entry `member` declare `size` bytes uncompressed, in its local header and in
    the central directory (a lie: its data stay as they are)."""
    data = bytearray(path.read_bytes())
    name = member.encode()
    local = data.find(b"PK\x03\x04")
    while local >= 0:
        n_len = struct.unpack_from("<H", data, local + 26)[0]
        if data[local + 30 : local + 30 + n_len] == name:
            struct.pack_into("<I", data, local + 22, size)
        local = data.find(b"PK\x03\x04", local + 4)
    central = data.find(b"PK\x01\x02")
    while central >= 0:
        n_len = struct.unpack_from("<H", data, central + 28)[0]
        if data[central + 46 : central + 46 + n_len] == name:
            struct.pack_into("<I", data, central + 24, size)
        central = data.find(b"PK\x01\x02", central + 4)
    path.write_bytes(bytes(data))


def test_a_member_declaring_3_gib_is_refused_from_the_zip_directory(tmp_path):
    # As a 3 GiB zero-filled member (3 MB compressed) would: refused before decompressing.
    path = add_member(thing(tmp_path), "extra.npy", npy("|u1", (3 * 2**30,), data=b"\0" * 64))
    _declare_size(path, "extra.npy", 3 * 2**30 + 128)
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1)
    refused(e, path, "declares 3072 MiB of arrays, more than", "at most 2 GiB")
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1, required=("a",), optional=())
    refused(e, path, "unknown members extra")


def test_zeros_within_deflate_s_ratio_load_and_the_bounds_are_named(tmp_path, monkeypatch):
    zeros = np.zeros(2**21)  # 16 MiB that deflate packs about 1030 to 1
    path = thing(tmp_path, a=zeros)
    assert path.stat().st_size < 2**16
    np.testing.assert_array_equal(load_npz(path, "thing", 1, ("a",), ())["a"], zeros)
    monkeypatch.setattr(artifacts, "MAX_COMPRESSION", 10)
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1, ("a",), ())
    refused(e, path, "declares 16 MiB of arrays", f"10 times the file's {path.stat().st_size}")
    monkeypatch.setattr(artifacts, "MAX_COMPRESSION", 1000)
    monkeypatch.setattr(artifacts, "MAX_ARTIFACT_BYTES", 2**20)
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1, ("a",), ())
    refused(e, path, "declares 16 MiB of arrays, more than 1 MiB")


@pytest.mark.parametrize(
    "descr, words",
    [
        ("|O", "dtype object is not a plain number or text dtype"),
        ([("x", "<f8"), ("y", "<i4")], "is not a plain number or text dtype"),
        ("<M8[s]", "dtype datetime64[s] is not a plain number"),
        (("<f8", (3,)), "is not a plain number or text dtype"),
    ],
)
def test_object_record_and_datetime_dtypes(tmp_path, descr, words):
    path = add_member(thing(tmp_path), "b.npy", npy(descr, (2,), data=b"\0" * 64))
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1)
    refused(e, path, "member 'b': ", words)


@pytest.mark.parametrize(
    "payload, words",
    [
        (npy("<f8", (2,), data=b"\0" * 16, version=(3, 0)), ".npy format version 3.0 is not read"),
        (b"\x93NUMPY\x02\x00" + struct.pack("<I", 2**31), ".npy header of 2147483648 bytes"),
        (b"\x93NUMPY\x01\x00" + struct.pack("<H", 500) + b"{", "truncated .npy header"),
        (b"PK not numpy at all", "no .npy magic"),
        (npy("<f8", (-1,)), "shape (-1,) is not a shape"),
        (npy("<f8", (2,))[:-20] + b"nonsense}".ljust(20), "unreadable .npy header"),
    ],
)
def test_bad_npy_headers(tmp_path, payload, words):
    path = add_member(thing(tmp_path), "b.npy", payload)
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1)
    refused(e, path, "member 'b': ", words)


def test_members_that_are_not_arrays_or_appear_twice(tmp_path):
    path = add_member(thing(tmp_path), "notes.txt", b"hello")
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1)
    refused(e, path, "member 'notes.txt' is not a .npy array")
    path = add_member(thing(tmp_path), "a.npy", npy("<i8", (1,), data=bytes(8)))
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1)
    refused(e, path, "member 'a' appears twice")


def test_fortran_order_big_endian_and_text_members_read_correctly(tmp_path):
    f = np.asfortranarray(np.arange(12.0).reshape(3, 4))
    big = np.arange(5, dtype=">i4")
    text = np.array(["hips", "spine"])
    path = thing(tmp_path, f=f, big=big, text=text, scalar=np.float32(2.5))
    d = load_npz(path, "thing", 1, required=("f", "big"), optional=("text", "scalar", "absent"))
    np.testing.assert_array_equal(d["f"], np.arange(12.0).reshape(3, 4))
    np.testing.assert_array_equal(d["big"], [0, 1, 2, 3, 4])
    assert d["text"].tolist() == ["hips", "spine"] and d["scalar"] == np.float32(2.5)
    assert set(d) == {"f", "big", "text", "scalar"}


@pytest.mark.parametrize("cut", [0.5, 0.9])
def test_a_truncated_or_corrupted_archive(tmp_path, cut):
    path = thing(tmp_path, a=np.arange(10_000.0))
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * cut)])
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1)
    refused(e, path, "not a readable .npz artifact")


def test_a_member_whose_data_fail_their_checksum(tmp_path):
    path = tmp_path / "crc.npz"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as zf:
        zf.writestr("__kind__.npy", npy("<U5", (), data="thing".encode("utf-32-le")))
        zf.writestr("__format_version__.npy", npy("<i8", (), data=struct.pack("<q", 1)))
        zf.writestr("a.npy", npy("<f8", (64,), data=np.arange(64.0).tobytes()))
    data = bytearray(path.read_bytes())
    at = data.find(np.arange(64.0).tobytes()[8:16])
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1)
    refused(e, path, "not a readable .npz artifact (BadZipFile)")


def test_stored_kind_reads_the_kind_alone(tmp_path):
    path = add_member(thing(tmp_path), "extra.npy", npy("<f8", (10**12,)))
    assert stored_kind(path) == "thing"
    bad = tmp_path / "bad.npz"
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("__kind__.npy", npy("<U5", (10**12,)))
    assert stored_kind(bad) is None


def test_running_out_of_memory_names_the_file(tmp_path, monkeypatch):
    path = thing(tmp_path)

    def no_memory(*args):
        raise MemoryError

    monkeypatch.setattr(artifacts, "_read_member", no_memory)
    with pytest.raises(ArtifactError) as e:
        load_npz(path, "thing", 1)
    refused(e, path, "out of memory")


def test_the_motions_artifact_refuses_unknown_members(tmp_path):
    from mocap.synth import synth_clips

    path = save_motions(tmp_path / "m.npz", synth_clips()[:1])
    assert len(load_motions(path)) == 1
    add_member(path, "payload.npy", npy("|u1", (8,), data=bytes(8)))
    with pytest.raises(ArtifactError) as e:
        load_motions(path)
    refused(e, path, "motions artifact has unknown members payload")


# --- 5. The graph artifact: bounds and whole-graph consistency ------------------------------


def small_graph() -> dict[str, np.ndarray]:
    """A consistent 2-node graph on one 8-frame clip, window 2 (k + 1 = 3 frames a transition):

    e0 segment v0 -> v1 (clip frames 0-3), e1 transition v0 -> v0, e2 transition v1 -> v0;
    node 0 branches (e0 by default), node 1 has e2 only. Store: 4 + 3 + 3 = 10 frames.
    """
    n = 10
    rot = np.zeros((n, 2, 4), dtype=np.float32)
    rot[..., 0] = 1.0
    delta = np.zeros((n, 3))
    delta[:, 1] = 0.04  # 1.2 m/s at 30 fps
    return {
        "fps": np.float64(30.0),
        "window": np.int64(2),
        "threshold": np.float64(0.3),
        "forward": np.array([0.0, 0.0, 1.0]),
        "skel_names": np.array(["Hips", "Spine"]),
        "skel_parents": np.array([-1, 0]),
        "skel_offsets": np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]]),
        "skel_channels": np.array(
            [
                "Xposition Yposition Zposition Zrotation Xrotation Yrotation",
                "Zrotation Xrotation Yrotation",
            ]
        ),
        "skel_end_sites": np.array([1]),
        "skel_end_offsets": np.array([[0.0, 0.1, 0.0]]),
        "positions": np.zeros((n, 2, 3), dtype=np.float32),
        "rotations": rot,
        "frame_delta": delta,
        "frame_edge": np.array([0, 0, 0, 0, 1, 1, 1, 2, 2, 2]),
        "frame_clip": np.zeros(n, dtype=np.int64),
        "frame_clip_frame": np.array([0, 1, 2, 3, 0, -1, -1, 4, -1, -1]),
        "edge_src": np.array([0, 0, 1]),
        "edge_dst": np.array([1, 0, 0]),
        "edge_start": np.array([0, 4, 7]),
        "edge_len": np.array([4, 3, 3]),
        "edge_kind": np.array([0, 1, 1], dtype=np.int8),
        "edge_cost": np.array([0.0, 0.1, 0.2]),
        "edge_offset": np.zeros((3, 3)),
        "edge_align": np.zeros((3, 3)),
        "node_clip": np.array([0, 0]),
        "node_frame": np.array([0, 4]),
        "node_out_ptr": np.array([0, 2, 3]),
        "node_out_edges": np.array([0, 1, 2]),
        "node_default_edge": np.array([0, 2]),
        "branch_nodes": np.array([0]),
        "clip_names": np.array(["walk"]),
        "clip_kinds": np.array(["walk"]),
        "clip_frames": np.array([8]),
        "lookahead": np.array([1.5]),
        "info_keys": np.array(["candidates"]),
        "info_values": np.array([2.0]),
        "frame_contact": np.zeros((n, 0, 2), dtype=bool),  # no legs
        "contact_ground": np.zeros((0, 2)),
        # The two transitions' target windows (2 frames each).
        "target_positions": np.zeros((2, 2, 2, 3), dtype=np.float32),
        "target_rotations": np.broadcast_to(rot[:1], (2, 2, 2, 4)).copy(),
        "target_contact": np.zeros((2, 2, 0, 2), dtype=bool),
    }


def graph_file(tmp_path: Path, version: int = VERSION, **changes) -> Path:
    arrays = small_graph()
    arrays.update({k: np.asarray(v) for k, v in changes.items()})
    return save_npz(tmp_path / "graph.npz", "graph", version, arrays)


def test_the_small_graph_loads_and_saves_back(tmp_path):
    g = load_graph(graph_file(tmp_path))
    assert (g.n_nodes, g.n_edges, g.n_frames) == (2, 3, 10)
    assert g.out_edges(0).tolist() == [0, 1] and g.branch_nodes.tolist() == [0]
    assert g.lookahead == 1.5 and g.info == {"candidates": 2.0}
    h = load_graph(save_graph(tmp_path / "again.npz", g))
    np.testing.assert_array_equal(h.frame_delta, g.frame_delta)
    assert h.lookahead == 1.5 and h.info == g.info


def test_a_graph_without_lookahead_loads_and_saves_back_without_one(tmp_path):
    g = load_graph(graph_file(tmp_path, lookahead=np.zeros(0)))
    assert g.lookahead is None
    again = save_graph(tmp_path / "again.npz", g)
    with np.load(again) as d:
        assert d["lookahead"].shape == (0,)
    assert load_graph(again).lookahead is None


@pytest.mark.parametrize(
    "lookahead, words",
    [
        (np.array([np.nan]), "graph array 'lookahead' holds NaN or infinity"),
        (np.array([-1.0]), "corrupt graph: lookahead -1 s is outside (0, 30] s"),
        (np.array([0.0]), "corrupt graph: lookahead 0 s is outside (0, 30] s"),
        (np.array([31.0]), "corrupt graph: lookahead 31 s is outside (0, 30] s"),
        (np.array([1.0, 2.0]), "lookahead holds 2 values, expected 1 (or 0: not annotated)"),
        (np.array(2.0), "graph array 'lookahead' has shape (), expected 1 axes"),
        (np.array(["2"]), "graph array 'lookahead' has dtype <U1, expected kind 'f'"),
    ],
)
def test_a_bad_lookahead_is_refused(tmp_path, lookahead, words):
    path = graph_file(tmp_path, lookahead=lookahead)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(e, path, words)


def test_a_graph_without_the_lookahead_member_is_refused(tmp_path):
    arrays = small_graph()
    del arrays["lookahead"]
    path = save_npz(tmp_path / "graph.npz", "graph", VERSION, arrays)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(e, path, "graph artifact is missing lookahead")


def test_an_older_graph_version_is_refused_with_what_to_do(tmp_path):
    """A version-1 graph (its look-ahead an info entry, its offsets edge_offset_1s), a version-2
    graph (no foot contacts) and one newer than this skulk."""
    arrays = small_graph()
    arrays["edge_offset_1s"] = arrays.pop("edge_offset")
    del arrays["lookahead"]
    arrays["info_keys"], arrays["info_values"] = np.array(["annotation_seconds"]), np.array([2.0])
    path = save_npz(tmp_path / "graph.npz", "graph", 1, arrays)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(
        e,
        path,
        "graph format version 1, this skulk reads version 4: rebuild it with "
        "`pipeline build-graph`",
    )
    v2 = small_graph()
    del v2["frame_contact"], v2["contact_ground"]
    path = save_npz(tmp_path / "v2.npz", "graph", 2, v2)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(e, path, "graph format version 2, this skulk reads version 4: rebuild it with")
    v3 = small_graph()
    del v3["target_positions"], v3["target_rotations"], v3["target_contact"]
    path = save_npz(tmp_path / "v3.npz", "graph", 3, v3)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(e, path, "graph format version 3, this skulk reads version 4: rebuild it with")
    newer = graph_file(tmp_path, version=5)
    with pytest.raises(ArtifactError) as e:
        load_graph(newer)
    assert refused(e, newer).endswith("graph format version 5, this skulk reads version 4")


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"fps": 1e12}, f"fps 1e+12 is outside [1, {MAX_FPS:g}]"),
        ({"fps": 1e-300}, "fps 1e-300 is outside [1, 1000]"),
        ({"fps": np.float64(np.inf)}, "'fps' holds NaN or infinity"),
        ({"threshold": -1.0}, "threshold -1 is outside [0, 10000] m"),
        ({"positions": np.full((10, 2, 3), 1e30, dtype=np.float32)}, "positions holds 1e+30"),
        ({"skel_offsets": np.array([[0, 0, 0], [0, 1e300, 0]])}, "skel_offsets holds 1e+300"),
        ({"edge_offset": np.full((3, 3), -2e4)}, f"edge_offset holds 20000, over {1e4:g}"),
        ({"edge_cost": np.array([0.0, -0.1, 0.2])}, "edge_cost must lie in [0, 10000] m"),
        ({"rotations": np.full((10, 2, 4), 0.9, dtype=np.float32)}, "not unit quaternions"),
    ],
)
def test_scalars_and_floats_out_of_bounds(tmp_path, changes, words):
    path = graph_file(tmp_path, **changes)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(e, path, words)


def test_a_frame_delta_faster_than_anyone_moves(tmp_path):
    delta = small_graph()["frame_delta"]
    delta[3, 0] = 1e300
    path = graph_file(tmp_path, frame_delta=delta)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(e, path, "frame_delta moves 1e+300 m in one frame", f"over {MAX_SPEED:g} m/s at 30 fps")
    delta[3, 0] = 0.0
    delta[5, 2] = 4.0
    path = graph_file(tmp_path, frame_delta=delta)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(e, path, "frame_delta turns 4 rad in one frame, over pi")


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"edge_len": np.array([4, 3, 3], dtype=np.uint64)}, None),  # converted: loads
        ({"edge_len": np.array([4, 3, 2**64 - 1], dtype=np.uint64)}, "past the int64 range"),
        ({"edge_len": np.array([4, 3, 11])}, "edge_len 11 is longer than the 10-frame store"),
        ({"edge_len": np.array([4, 0, 3])}, "edge_len must be at least 1 frame (found 0)"),
        ({"edge_dst": np.array([1, 0, 9])}, "edge_dst names a missing node (9; there are 2)"),
        ({"node_out_edges": np.array([0, 1, -2])}, "node_out_edges holds a negative index (-2)"),
        ({"frame_clip_frame": np.full(10, -5)}, "frame_clip_frame holds a value below -1 (-5)"),
        ({"window": np.int64(11)}, "window 11 is longer than the 10-frame store"),
        ({"edge_kind": np.array([0, 1, 2], dtype=np.int8)}, "edge_kind is not 0 or 1 (found 2)"),
        ({"edge_kind": np.array([0.0, 1.0, 1.0])}, "'edge_kind' has dtype float64"),
        ({"edge_start": np.array([0, 4, 7], dtype=bool)}, "'edge_start' has dtype bool"),
    ],
)
def test_integer_arrays_kinds_and_ranges(tmp_path, changes, words):
    path = graph_file(tmp_path, **changes)
    if words is None:
        g = load_graph(path)
        assert g.edge_len.dtype == np.int64 and g.edge_len.tolist() == [4, 3, 3]
        assert (g.edge_start + g.edge_len).tolist() == [4, 7, 10]
        return
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(e, path, words)


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"node_out_ptr": np.array([0, 3, 2])}, "node_out_ptr is not a CSR index"),
        ({"node_out_ptr": np.array([0, 3, 3])}, "node 1 has no out-edge"),
        (
            {"node_out_edges": np.array([2, 1, 0])},
            "node_out_edges lists edge 2 among the out-edges of node 0, but it leaves node 1",
        ),
        ({"node_out_edges": np.array([0, 0, 2])}, "must list every edge exactly once"),
        (
            {"node_default_edge": np.array([0, 1])},
            "node_default_edge of node 1 is edge 1, which leaves node 0",
        ),
        ({"branch_nodes": np.array([1])}, "branch_nodes must be the 1 nodes with 2 or more"),
        ({"branch_nodes": np.zeros(0, dtype=np.int64)}, "branch_nodes must be the 1 nodes"),
        ({"edge_start": np.array([0, 3, 7])}, "edges must play consecutive ranges"),
        ({"frame_edge": np.array([0, 0, 0, 1, 1, 1, 1, 2, 2, 2])}, "frame_edge does not name"),
        ({"node_frame": np.array([0, 8])}, "node_frame runs past its clip's frames"),
    ],
)
def test_whole_graph_consistency(tmp_path, changes, words):
    path = graph_file(tmp_path, **changes)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(e, path, "corrupt graph: ", words)


def test_a_graph_with_an_unknown_member(tmp_path):
    path = add_member(graph_file(tmp_path), "extra.npy", npy("<f8", (10**12,)))
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    refused(e, path, "graph artifact has unknown members extra")


def test_a_distances_artifact_with_text_for_indices(tmp_path):
    from graph.io import load_distances

    arrays = {
        "fps": np.float64(30.0),
        "window": np.int64(2),
        "ceiling": np.full((1, 1), 0.5),
        "threshold": np.full((1, 1), 0.3),
        "clip_names": np.array(["walk"]),
        "clip_frames": np.array([10]),
        "window_clip": np.zeros(5, dtype=np.int64),
        "window_start": np.arange(5),
        "minima_src": np.array([0]),
        "minima_dst": np.array([3]),
        "minima_dist": np.array([0.1]),
        "small": np.full((2, 2), np.nan, dtype=np.float32),  # unsampled entries are NaN
        "small_step": np.int64(4),
    }
    path = save_npz(tmp_path / "d.npz", "distances", 1, arrays)
    assert load_distances(path)["minima_dst"].tolist() == [3]
    arrays["minima_src"] = np.array(["zero"])
    path = save_npz(tmp_path / "d.npz", "distances", 1, arrays)
    with pytest.raises(ArtifactError) as e:
        load_distances(path)
    refused(e, path, "corrupt distances artifact: minima_src has dtype <U4, expected kind 'iu'")


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("positions", 1e300, "positions holds 1e+300 m, over 100000 m"),
        ("offsets", -2e5, "offsets holds 2e+05 m, over 100000 m"),
        ("clip_source_fps", 1e12, "clip_source_fps must be NaN or between 1 and 10000 fps"),
    ],
)
def test_a_motions_artifact_out_of_bounds(tmp_path, key, value, words):
    from mocap.synth import synth_clips

    path = save_motions(tmp_path / "m.npz", synth_clips()[:1])
    with np.load(path) as z:
        d = dict(z)
    d[key] = np.full_like(d[key], value)
    np.savez(path, **d)
    with pytest.raises(ArtifactError) as e:
        load_motions(path)
    refused(e, path, f"motions artifact: {words}")
