"""One way to write and read every `.npz` artifact: a kind, a format version, atomic writes."""

from __future__ import annotations

import os
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .errors import ArtifactError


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
    if not path.is_file():
        raise ArtifactError(str(path), "no such file")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise ArtifactError(
            str(path), f"not a readable .npz artifact ({exc.__class__.__name__})"
        ) from None
    found = str(data.pop("__kind__", "")) or None
    if found != kind:
        raise ArtifactError(str(path), f"expected a {kind} artifact, found {found or 'no kind'}")
    got = int(data.pop("__format_version__", -1))
    if got != version:
        raise ArtifactError(
            str(path), f"{kind} format version {got}, this skulk reads version {version}"
        )
    missing = [k for k in required if k not in data]
    if missing:
        raise ArtifactError(str(path), f"{kind} artifact is missing {', '.join(missing)}")
    return data
