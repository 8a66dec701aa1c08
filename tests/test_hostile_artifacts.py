"""Hostile `.npz` artifacts: an ArtifactError naming the file (and the member, field or bound)
before anything large is allocated or decompressed, or a correct load.

The archives are made here: members whose .npy headers declare a trillion elements, zip entries
declaring gigabytes, object dtypes.
"""

from __future__ import annotations

import io
import struct
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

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
