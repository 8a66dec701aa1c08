"""One way to write and read every `.npz` artifact: a kind, a format version, atomic writes."""

from __future__ import annotations

import os
import tempfile
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .errors import ArtifactError, not_a_file


def save_npz(
    path: str | os.PathLike, kind: str, version: int, arrays: Mapping[str, np.ndarray]
) -> Path:
    """Write arrays to `path` atomically (temporary file in the same folder, then rename).

    `kind` and `version` are stored as `__kind__` and `__format_version__`; nothing is pickled.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in payload.items():
        if v.dtype == object:
            raise TypeError(f"artifact array {k!r} has dtype object; store plain arrays only")
    payload["__kind__"] = np.array(kind)
    payload["__format_version__"] = np.array(version, dtype=np.int64)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **payload)
        # mkstemp makes the file private; an artifact is an ordinary file (umask applies).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def load_npz(
    path: str | os.PathLike, kind: str, version: int, required: tuple[str, ...] = ()
) -> dict[str, np.ndarray]:
    """Read an artifact written by `save_npz`, checking its kind, version and required keys."""
    path = Path(path)
    try:
        is_file = path.is_file()  # (an unsearchable folder raises PermissionError here)
    except OSError as exc:
        raise ArtifactError(str(path), f"cannot read file ({exc.strerror or exc})") from None
    if not is_file:
        raise ArtifactError(str(path), not_a_file(path, kind))
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            # A plain .npy array (np.load returns the array itself, not an archive).
            raise ArtifactError(str(path), "not a skulk artifact (a single .npy array, not .npz)")
        with z:
            data = {k: z[k] for k in z.files}
    except (
        zipfile.BadZipFile,
        zlib.error,
        NotImplementedError,
        ValueError,
        OSError,
        EOFError,
    ) as exc:
        raise ArtifactError(
            str(path), f"not a readable .npz artifact ({exc.__class__.__name__})"
        ) from None
    if "__kind__" not in data:
        raise ArtifactError(str(path), f"expected a {kind} artifact, found no kind")
    raw_kind = data.pop("__kind__")
    found = str(raw_kind) if raw_kind.ndim == 0 and raw_kind.dtype.kind == "U" else None
    if found != kind:
        shown = (found or "an empty kind") if found is not None else describe_value(raw_kind)
        raise ArtifactError(str(path), f"expected a {kind} artifact, found {shown}")
    if "__format_version__" not in data:
        raise ArtifactError(str(path), "not a skulk artifact (no format version)")
    raw_version = data.pop("__format_version__")
    got = _whole_number(raw_version)
    if got is None:
        raise ArtifactError(
            str(path),
            f"{kind} format version must be a whole number, got {describe_value(raw_version)}",
        )
    if got != version:
        raise ArtifactError(
            str(path), f"{kind} format version {got}, this skulk reads version {version}"
        )
    missing = [k for k in required if k not in data]
    if missing:
        raise ArtifactError(str(path), f"{kind} artifact is missing {', '.join(missing)}")
    return data


def stored_kind(path: str | os.PathLike) -> str | None:
    """The kind of the skulk artifact at `path` (read alone, without the arrays), or None when
    the file is not one."""
    try:
        with np.load(path, allow_pickle=False) as z:
            raw = z["__kind__"]
    except Exception:  # noqa: BLE001 (any unreadable file or non-artifact alike: not one)
        return None
    return str(raw) if raw.ndim == 0 and raw.dtype.kind == "U" else None


def _whole_number(a: np.ndarray) -> int | None:
    """The int held by a 0-d integer array (or a float one holding a whole number), else None."""
    if a.ndim != 0:
        return None
    if a.dtype.kind in "iu":
        return int(a)
    if a.dtype.kind == "f" and np.isfinite(a) and float(a).is_integer():
        return int(a)
    return None


def describe_value(a: np.ndarray) -> str:
    """A short one-line description of a stored value for error messages: its repr (cut at 40
    characters), or its shape for an array."""
    if a.ndim != 0:
        return f"an array of shape {a.shape}"
    text = repr(a.item())
    return text if len(text) <= 40 else text[:37] + "..."
