"""The result of a training run (`TrainResult`) and its checkpoint, an atomic .npz.

    result = TrainResult.empty(settings, sim.checksum)   # states (n, D), alphas (n, D + 1), ...
    result.save_checkpoint(path); TrainResult.load_checkpoint(path, settings, sim.checksum)

A checkpoint belongs to one `fingerprint` (the settings and the graph checksum) and is refused
for any other, as is one whose arrays are not of the kinds, shapes and values it writes.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mocap.artifacts import load_npz, save_npz
from mocap.errors import ArtifactError

from .sampling import SampleResult
from .settings import TrainSettings

CHECKPOINT_KIND = "training-checkpoint"
CHECKPOINT_VERSION = 4


def fingerprint(settings: TrainSettings, checksum: str) -> str:
    """What a checkpoint belongs to: the settings and the graph."""
    return hashlib.sha256((settings.to_json() + checksum).encode()).hexdigest()


@dataclass
class TrainResult:
    """All sample states of a run, in index order (n,): states (n, D), alphas (n, P), scores,
    mean scores; nodes, starts (n, 3), t0s, scenario indices; the settings and graph checksum."""

    settings: TrainSettings
    graph_checksum: str
    states: np.ndarray
    alphas: np.ndarray
    scores: np.ndarray
    mean_scores: np.ndarray
    scenarios: np.ndarray
    nodes: np.ndarray
    starts: np.ndarray
    t0s: np.ndarray
    done: np.ndarray

    @classmethod
    def empty(cls, settings: TrainSettings, checksum: str) -> TrainResult:
        n = settings.budget.states
        d = settings.spec.dim
        return cls(
            settings,
            checksum,
            np.zeros((n, d)),
            np.zeros((n, d + 1)),
            np.full(n, np.nan),
            np.full(n, np.nan),
            np.zeros(n, dtype=np.int64),
            np.zeros(n, dtype=np.int64),
            np.zeros((n, 3)),
            np.zeros(n),
            np.zeros(n, dtype=bool),
        )

    def add(self, r: SampleResult) -> None:
        i = r.index
        self.states[i], self.alphas[i] = r.state, r.alpha
        self.scores[i], self.mean_scores[i] = r.score, r.mean_score
        self.scenarios[i], self.nodes[i], self.starts[i], self.t0s[i] = (
            r.scenario,
            r.node,
            r.start,
            r.t0,
        )
        self.done[i] = True

    @property
    def complete(self) -> bool:
        return bool(self.done.all())

    _ARRAYS = (
        "states",
        "alphas",
        "scores",
        "mean_scores",
        "scenarios",
        "nodes",
        "starts",
        "t0s",
        "done",
    )

    def save_checkpoint(self, path: str | os.PathLike) -> Path:
        """Atomic checkpoint of the finished sample states."""
        arrays = {k: getattr(self, k) for k in self._ARRAYS}
        arrays.update(
            settings=np.array(self.settings.to_json()),
            graph_checksum=np.array(self.graph_checksum),
            fingerprint=np.array(fingerprint(self.settings, self.graph_checksum)),
        )
        return save_npz(path, CHECKPOINT_KIND, CHECKPOINT_VERSION, arrays)

    @classmethod
    def load_checkpoint(cls, path, settings: TrainSettings, checksum: str) -> TrainResult:
        """Read a checkpoint and check it belongs to these settings and this graph."""
        p = str(path)
        d = load_npz(
            path,
            CHECKPOINT_KIND,
            CHECKPOINT_VERSION,
            (*cls._ARRAYS, "settings", "graph_checksum", "fingerprint"),
            optional=(),
            remake="remove it (pipeline train without --resume starts over)",
        )
        if str(d["graph_checksum"]) != checksum:
            raise ArtifactError(p, "checkpoint was made with a different motion graph")
        if str(d["fingerprint"]) != fingerprint(settings, checksum):
            raise ArtifactError(
                p,
                "checkpoint was made with different training settings "
                "(budget, state, seed, ...); remove it or use the same options",
            )
        out = cls.empty(settings, checksum)
        for k in cls._ARRAYS:
            a, like = d[k], getattr(out, k)
            if a.shape != like.shape or a.dtype.kind not in _KINDS[like.dtype.kind]:
                raise ArtifactError(
                    p,
                    f"checkpoint array {k!r} must be {_WHAT[like.dtype.kind]} of shape "
                    f"{like.shape}, got {a.dtype} of shape {a.shape}",
                )
            setattr(out, k, a.astype(like.dtype))
        done = out.done
        for k in ("states", "alphas", "scores", "mean_scores", "starts", "t0s"):
            if not np.all(np.isfinite(getattr(out, k)[done])):
                raise ArtifactError(p, f"checkpoint array {k!r} is not finite at finished states")
        return out


# The dtype kinds a checkpoint array may have, by the kind of the array it is read into.
_KINDS = {"f": "fiu", "i": "iu", "b": "b"}
_WHAT = {"f": "numbers", "i": "whole numbers", "b": "true or false"}
