"""Skeletons, clips and forward kinematics: arrays over frames and joints, meters and seconds."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from . import quat

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")


def skeleton_problem(parents, names, channels, end_sites) -> str | None:
    """What is wrong with a stored skeleton, or None: a depth-first joint tree with one root
    (joint 0), unique joint names, known BVH channel names (0 or 3 rotations each, none twice),
    End Sites on existing joints. parents (J,) int, names (J,), channels (J,) space-separated
    channel names per joint, end_sites (E,) int."""
    parents = np.asarray(parents).astype(np.int64)
    j = len(parents)
    if j == 0:
        return "has no joints"
    if parents[0] != -1:
        return f"root (joint 0) has parent {int(parents[0])}, expected -1"
    later = np.flatnonzero((parents[1:] < 0) | (parents[1:] >= np.arange(1, j))) + 1
    if later.size:
        i = int(later[0])
        parent = int(parents[i])
        return f"joint {i} has parent {parent} (parents must be earlier joints; one root only)"
    names = [str(n) for n in names]
    if len(set(names)) != j:
        dup = next(n for i, n in enumerate(names) if n in names[:i])
        return f"has duplicate joint name {dup!r}"
    known = POSITION_CHANNELS + ROTATION_CHANNELS
    for i, text in enumerate(channels):
        chans = str(text).split()
        unknown = [c for c in chans if c not in known]
        if unknown:
            return f"joint {names[i]!r} has unknown channel name {unknown[0][:40]!r}"
        if len(set(chans)) != len(chans):
            return f"joint {names[i]!r} lists a channel twice"
        n_rot = sum(c in ROTATION_CHANNELS for c in chans)
        if n_rot not in (0, 3):
            return f"joint {names[i]!r} has {n_rot} rotation channels (need 0 or 3)"
    ends = np.asarray(end_sites).astype(np.int64)
    wrong = np.flatnonzero((ends < 0) | (ends >= j))
    if wrong.size:
        return f"End Site parent {int(ends[wrong[0]])} is not one of the {j} joints"
    return None


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy in depth-first order (parents come before children).

    names: (J,) joint names; parents: (J,) int parent index, -1 for the root;
    offsets: (J, 3) rest translation from the parent in meters;
    channels: per joint, the BVH channel names in file order (kept so clips write back as read);
    end_sites: (E,) parent joint of each End Site; end_offsets: (E, 3) meters.
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    end_offsets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def n_joints(self) -> int:
        return len(self.names)

    @property
    def pelvis(self) -> int:
        """The joint that carries the body: the first joint with two or more children.

        Files differ in where the world translation sits (CMU on the root `hip`, Bandai Namco on
        `Hips` under a ground-level `joint_Root`); the branching joint is the hips in both.
        """
        counts = np.bincount(self.parents[self.parents >= 0], minlength=self.n_joints)
        branching = np.flatnonzero(counts >= 2)
        return int(branching[0]) if branching.size else 0

    def index(self, name: str) -> int:
        return self.names.index(name)

    def rotation_order(self, j: int) -> str:
        """The joint's Euler order from its channels, e.g. "ZXY" ("" when it has none)."""
        return "".join(c[0] for c in self.channels[j] if c in ROTATION_CHANNELS)

    def has_position(self, j: int) -> bool:
        return any(c in POSITION_CHANNELS for c in self.channels[j])

    def same_as(self, other: Skeleton, tol: float = 1e-6) -> bool:
        """True when both have the same joints, parents and offsets (within tol meters)."""
        return (
            self.names == other.names
            and np.array_equal(self.parents, other.parents)
            and np.allclose(self.offsets, other.offsets, atol=tol)
        )


@dataclass(eq=False)
class Clip:
    """One motion: local joint transforms over frames.

    positions: (F, J, 3) local translations in meters (the offset, or the file's position channels);
    rotations: (F, J, 4) local unit quaternions (w, x, y, z); frame_time: seconds per frame;
    source: the file it was read from; source_fps: that file's frame rate (None if made in memory).
    """

    skeleton: Skeleton
    positions: np.ndarray
    rotations: np.ndarray
    frame_time: float
    name: str = ""
    source: str = ""
    source_fps: float | None = None

    @property
    def n_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.n_frames - 1) * self.frame_time

    @property
    def root_positions(self) -> np.ndarray:
        """(F, 3) world position of the pelvis in meters."""
        pelvis = self.skeleton.pelvis
        _, world_pos = forward_kinematics(
            self.skeleton, self.positions, self.rotations, upto=pelvis
        )
        return world_pos[:, pelvis]

    def world(self) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (F, J, 4) and positions (F, J, 3) in meters."""
        return forward_kinematics(self.skeleton, self.positions, self.rotations)

    def slice(self, start: int, stop: int) -> Clip:
        """Frames start:stop (a view, like any numpy slice)."""
        return replace(
            self, positions=self.positions[start:stop], rotations=self.rotations[start:stop]
        )


def joint_levels(parents: np.ndarray) -> list[np.ndarray]:
    """Joint indices grouped by depth in the tree (roots first); parents come before children."""
    return list(_levels(np.asarray(parents, dtype=np.int64).tobytes()))


@lru_cache(maxsize=64)
def _levels(parents_bytes: bytes) -> tuple[np.ndarray, ...]:
    parents = np.frombuffer(parents_bytes, dtype=np.int64)
    depth = np.zeros(len(parents), dtype=np.int64)
    for j, p in enumerate(parents):
        if p >= 0:
            depth[j] = depth[p] + 1
    levels = [np.flatnonzero(depth == d) for d in range(int(depth.max(initial=0)) + 1)]
    for level in levels:
        level.setflags(write=False)  # shared between calls
    return tuple(levels)


_NEXT = np.array([1, 2, 0])  # cross products by index: (u x v)_i = u_j v_k - u_k v_j
_PREV = np.array([2, 0, 1])


def _qmul_soa(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions stored components first: (4, ...)."""
    aw, av = a[0], a[1:]
    bw, bv = b[0], b[1:]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[0] = aw * bw - (av * bv).sum(axis=0)
    out[1:] = aw * bv + bw * av + av[_NEXT] * bv[_PREV] - av[_PREV] * bv[_NEXT]
    return out


def _qrot_soa(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors (3, ...) by unit quaternions (4, ...), components first."""
    w, u = q[0], q[1:]
    t = 2.0 * (u[_NEXT] * v[_PREV] - u[_PREV] * v[_NEXT])
    return v + w * t + (u[_NEXT] * t[_PREV] - u[_PREV] * t[_NEXT])


FK_CHUNK = 512  # frames per block: keeps each block's arrays in cache, so time stays linear


def forward_kinematics(
    skeleton: Skeleton, positions: np.ndarray, rotations: np.ndarray, upto: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (..., J, 4) and positions (..., J, 3) from local ones.

    Vectorized over all leading axes (frames, agents) and over the joints of one tree depth, so
    the Python loop runs once per depth level (about 10 for a human), not once per joint. The
    arrays are worked on components first, (4, J, N), so every operation streams contiguous
    memory (about 4x faster than the (N, J, 4) layout on 3000-frame clips), in blocks of
    FK_CHUNK frames that stay in cache (10x the frames takes 10x the time, not more).
    With `upto`, joints after that index are left at zero (a cheap root-only query).
    """
    n_joints = len(skeleton.parents)
    lead = np.broadcast_shapes(np.shape(rotations)[:-2], np.shape(positions)[:-2])
    rot = np.broadcast_to(rotations, lead + (n_joints, 4)).reshape(-1, n_joints, 4)
    pos = np.broadcast_to(positions, lead + (n_joints, 3)).reshape(-1, n_joints, 3)
    n = rot.shape[0]
    world_rot = np.empty((n, n_joints, 4))
    world_pos = np.empty((n, n_joints, 3))
    for start in range(0, n, FK_CHUNK):
        block = slice(start, min(n, start + FK_CHUNK))
        world_rot[block], world_pos[block] = _fk_block(skeleton, pos[block], rot[block], upto)
    return world_rot.reshape(lead + (n_joints, 4)), world_pos.reshape(lead + (n_joints, 3))


def _fk_block(skeleton: Skeleton, pos: np.ndarray, rot: np.ndarray, upto: int | None):
    """FK of (N, J, 3) positions and (N, J, 4) rotations, returned as (N, J, 4), (N, J, 3)."""
    parents = skeleton.parents
    local_r = np.ascontiguousarray(rot.transpose(2, 1, 0), dtype=float)
    local_p = np.ascontiguousarray(pos.transpose(2, 1, 0), dtype=float)
    # Every joint is written unless `upto` leaves the later ones at zero.
    world_r = np.empty_like(local_r) if upto is None else np.zeros_like(local_r)
    world_p = np.empty_like(local_p) if upto is None else np.zeros_like(local_p)
    for level in joint_levels(parents):
        idx = level if upto is None else level[level <= upto]
        if idx.size == 0:
            continue
        par = parents[idx]
        if par[0] < 0:  # a level holds only roots or only children
            world_r[:, idx] = local_r[:, idx]
            world_p[:, idx] = local_p[:, idx]
            continue
        parent_r = world_r[:, par]
        world_r[:, idx] = _qmul_soa(parent_r, local_r[:, idx])
        world_p[:, idx] = world_p[:, par] + _qrot_soa(parent_r, local_p[:, idx])
    return world_r.transpose(2, 1, 0), world_p.transpose(2, 1, 0)


def end_site_positions(
    skeleton: Skeleton, world_rot: np.ndarray, world_pos: np.ndarray
) -> np.ndarray:
    """World positions (..., E, 3) of the End Sites from world joint transforms."""
    e = skeleton.end_sites
    return world_pos[..., e, :] + quat.mul_vec(world_rot[..., e, :], skeleton.end_offsets)
