"""Skeletons, clips and forward kinematics: arrays over frames and joints, meters and seconds."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import quat

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")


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
    depth = np.zeros(len(parents), dtype=np.int64)
    for j, p in enumerate(parents):
        if p >= 0:
            depth[j] = depth[p] + 1
    return [np.flatnonzero(depth == d) for d in range(int(depth.max(initial=0)) + 1)]


def _qmul_soa(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions stored components first: (4, ...)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _qrot_soa(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors (3, ...) by unit quaternions (4, ...), components first."""
    w, x, y, z = q
    vx, vy, vz = v
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return np.stack(
        [
            vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx),
        ]
    )


def forward_kinematics(
    skeleton: Skeleton, positions: np.ndarray, rotations: np.ndarray, upto: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (..., J, 4) and positions (..., J, 3) from local ones.

    Vectorized over all leading axes (frames, agents) and over the joints of one tree depth, so
    the Python loop runs once per depth level (about 10 for a human), not once per joint. The
    arrays are worked on components first, (4, J, N), so every operation streams contiguous
    memory (about 4x faster than the (N, J, 4) layout on 3000-frame clips).
    With `upto`, joints after that index are left at zero (a cheap root-only query).
    """
    parents = skeleton.parents
    n_joints = len(parents)
    lead = np.broadcast_shapes(np.shape(rotations)[:-2], np.shape(positions)[:-2])
    rot = np.broadcast_to(rotations, lead + (n_joints, 4)).reshape(-1, n_joints, 4)
    pos = np.broadcast_to(positions, lead + (n_joints, 3)).reshape(-1, n_joints, 3)
    local_r = np.ascontiguousarray(rot.transpose(2, 1, 0), dtype=float)
    local_p = np.ascontiguousarray(pos.transpose(2, 1, 0), dtype=float)
    world_r = np.zeros_like(local_r)
    world_p = np.zeros_like(local_p)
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
    world_rot = np.ascontiguousarray(world_r.transpose(2, 1, 0)).reshape(lead + (n_joints, 4))
    world_pos = np.ascontiguousarray(world_p.transpose(2, 1, 0)).reshape(lead + (n_joints, 3))
    return world_rot, world_pos


def end_site_positions(
    skeleton: Skeleton, world_rot: np.ndarray, world_pos: np.ndarray
) -> np.ndarray:
    """World positions (..., E, 3) of the End Sites from world joint transforms."""
    e = skeleton.end_sites
    return world_pos[..., e, :] + quat.mul_vec(world_rot[..., e, :], skeleton.end_offsets)
