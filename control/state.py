"""The agent's state (section 4): shape-context occupancy bins plus an enemy bit, batched.

Bins are log-polar around the agent in its own heading frame (Belongie et al. 2002): `rings`
annuli between radii `ring_edges` (log-spaced by default: 0.5, 1, 2, 4 m) times `sectors` angular
sectors; sector k is centred at angle 2 pi k / sectors from the agent's heading (sector 0 straight
ahead, angles turning like headings, +Z toward +X). A bin is occupied (1) when its centre, at the
annulus' mid radius, lies inside a crate. The enemy bit is 1 when some enemy sees the agent here
(control.world.sight.enemy_sees, so the bit predicts the reward's F term).

The state vector (float64 zeros and ones, for the interpolator) is laid out as `[bins
ring-major (ring 0 sectors 0..S-1, ring 1 ...) | enemy bit | standing bit | patience |
contact]`; the reduced modes of the paper's comparison drop a part: "full" (R*S + 1),
"no-obstacles" (1: enemy bit only), "no-enemies" (R*S).
The standing bit (`StateSpec.standing`, in every mode when on) is our addition: the agent's own
motion, 1 when it stands (root slower than graph.motion_graph.STANDING_SPEED). The paper's graph
could walk backwards (its Figure 3); ours (Bandai Namco) can only stop and start forward, so
an agent that stopped facing away from its waypoint sees every start predict a larger distance
at the look-ahead and would stand for ever. With the bit, alpha(s) can price standing still by
state: worth it while an enemy would see the agent, a loss otherwise.

The patience component (`StateSpec.patience`, after the standing bit; our addition) is 1 when
the agent knows an enemy is about and is hidden standing still: in s_t, it remembers an enemy
that is still present, stands, and that enemy does not see it; in s_{t+1}, the same for an
alternative whose own annotated way stands at the look-ahead with the enemy bit 0 (not its
continuations: a walk that could stop later is not waiting). The paper's state cannot tell "an
enemy I cannot see" from "no enemy", and a two-second prediction cannot see that a guard will
come back: with this component alpha(s) can pay for waiting in hiding (the paper's Figure 5).
It needs the agent's memory: `current_state` fills it when given `memory`, `predicted_state`
leaves it 0 and `set_patience` fills it from `alert(snapshot, memory)`, as control.simulate
does (`Simulation.alternatives`).

The contact component (`StateSpec.contact`, last; our addition, in the modes with bins) is 1 when
the agent's disc at the state's place touches a crate: the I(p) of Eq. 1 itself, now and at the
look-ahead. The bins cannot tell it: a bin centre lies inside a crate only once the crate is
nearer than the innermost ring's mid radius (0.25 m with control.training's inner ring, 0.75 m
with the default rings), and the 0.3 m disc touches it before that. Without it an agent hidden
behind a wall stood for half a minute pressed 4 cm into it, the patience component paying for
the wait and nothing in s_{t+1} for the collision.

    spec = StateSpec()                                      # 3 rings x 8 sectors, full
    s_t = current_state(spec, snap, positions, headings)    # (A, D)
    memory = nearest_seen_enemy(snap, positions, memory)    # control.world.sight: last seen (A,)
    ahead = snap.extrapolate(horizon)                       # share between all alternatives
    s_next = predicted_state(spec, ahead, future_pos, future_head, memory)  # (A, K, D)
    s_t, s_n = decision_states(spec, snap, ahead, positions, headings, p, h, mem)  # (A, D), (n, D)

`StateSpec.continuations` (our addition) names extra ways past each alternative whose predicted
states judge it too (control.simulate.SimGraph.prediction_offsets, Alternatives.goodness).
`predicted_state` implements the paper's prediction: the agent at its predicted position and
heading, crates and the last seen enemy moved on at their current velocities (`ahead`), sight
re-tested there (an enemy that faces the way it walks is predicted to look all around, as it may
have turned: control.world.model.Snapshot.extrapolate). `decision_states` gives both states of one
decision (agents now, n predicted places (n, 2), (n,) with their memory) in fewer numpy calls:
the run-time path.
`memory` broadcasts against the leading shape of the positions; -1 means no enemy seen yet (bit 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from mocap.errors import ConfigError

from .world.geometry import box_frame, joined_boxes, point_box_distance
from .world.reward import intersects
from .world.sight import enemy_sees, enemy_sees_one, one_enemy_sees

MODES = ("full", "no-obstacles", "no-enemies")
# Rules of the extra continuations an alternative can be judged by (control.simulate): at every
# later branch point within the look-ahead take the alternative that travels least ("stop") or
# turns most to the left or to the right.
CONTINUATIONS = ("stop", "left", "right")


@dataclass(frozen=True)
class StateSpec:
    """Layout of the state vector: ring edges (R+1,) m, sectors S, mode (see MODES), and whether
    the standing bit ends it; continuations: the rules (CONTINUATIONS) of the extra ways past
    each alternative whose predicted states it is judged by, besides the annotated one (our
    addition; () is the paper's single prediction); midway: the enemy bit of s_{t+1} is also 1
    when the agent would be seen halfway there (our addition; False is the paper's rule);
    patience: a last component, 1 when the agent remembers an enemy that is still present and
    stands out of its sight (s_t), or the alternative itself stands out of its predicted sight at
    the look-ahead (s_{t+1}; our addition, needs the enemy and standing bits; False: none);
    contact: a last component, 1 when the agent's disc at the state's place touches a crate (the
    I(p) of Eq. 1 there; our addition, in the layouts with bins; False: none); aware: the agent
    knows every present enemy, seen or not, and its memory
    (control.world.sight.nearest_seen_enemy) is the nearest present one (our addition; False is
    the paper's last seen enemy); sight_margin and sight_spread: the enemy bit of s_{t+1} is also
    1 when the enemy would see a point sight_margin + sight_spread x (the distance from the agent
    to the predicted place) meters to either side of the predicted place, across its line of
    sight (control.world.sight; our addition, 0 and 0 are the paper's centre point)."""

    mode: str = "full"
    ring_edges: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0)
    sectors: int = 8
    standing: bool = False
    continuations: tuple[str, ...] = ()
    midway: bool = False
    patience: bool = False
    contact: bool = False
    aware: bool = False
    sight_margin: float = 0.0
    sight_spread: float = 0.0

    def __post_init__(self):
        if self.mode not in MODES:
            raise ConfigError(f"state mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        edges = tuple(float(e) for e in self.ring_edges)
        if (
            len(edges) < 2
            or edges[0] < 0
            or any(b <= a for a, b in zip(edges, edges[1:], strict=False))
        ):
            raise ConfigError(f"state ring_edges must be >= 2 increasing radii >= 0 m, got {edges}")
        if int(self.sectors) < 1:
            raise ConfigError(f"state sectors must be >= 1, got {self.sectors}")
        object.__setattr__(self, "ring_edges", edges)
        object.__setattr__(self, "sectors", int(self.sectors))
        object.__setattr__(self, "standing", bool(self.standing))
        rules = tuple(str(r) for r in self.continuations)
        bad = [r for r in rules if r not in CONTINUATIONS]
        if bad or len(set(rules)) != len(rules):
            raise ConfigError(
                f"state continuations must be distinct names of {', '.join(CONTINUATIONS)}, "
                f"got {list(rules)}"
            )
        object.__setattr__(self, "continuations", rules)
        object.__setattr__(self, "midway", bool(self.midway))
        object.__setattr__(self, "patience", bool(self.patience))
        object.__setattr__(self, "contact", bool(self.contact))
        object.__setattr__(self, "aware", bool(self.aware))
        for name, unit in (("sight_margin", " m"), ("sight_spread", " m per m")):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"state {name} must be a finite number >= 0{unit}, got {v}")
            object.__setattr__(self, name, v)

    def margin(self, travelled: np.ndarray | None) -> float | np.ndarray:
        """The sight margin (m) of predicted places `travelled` (...) m from the agent (None:
        not known, allowed only without a spread)."""
        if self.sight_spread == 0:
            return self.sight_margin
        if travelled is None:
            raise ConfigError("this state layout has a sight spread: pass travelled=")
        spread = self.sight_spread * np.asarray(travelled, dtype=float)
        return self.sight_margin + spread if self.sight_margin else spread

    @classmethod
    def log_polar(
        cls,
        rings: int = 3,
        sectors: int = 8,
        inner: float = 0.5,
        outer: float = 4.0,
        mode: str = "full",
    ) -> StateSpec:
        """`rings` log-spaced annuli from `inner` to `outer` meters, `sectors` sectors each."""
        if not (rings >= 1 and 0 < inner < outer):
            raise ConfigError(
                f"state: need rings >= 1 and 0 < inner < outer, got {rings}, {inner}, {outer}"
            )
        return cls(mode, tuple(np.geomspace(inner, outer, rings + 1)), sectors)

    def with_mode(self, mode: str) -> StateSpec:
        return replace(self, mode=mode)

    # The layout's numbers are read several times per decision: computed once per spec.
    @cached_property
    def rings(self) -> int:
        return len(self.ring_edges) - 1

    @cached_property
    def n_bins(self) -> int:
        """Occupancy bins in the geometry (whatever the mode)."""
        return self.rings * self.sectors

    @cached_property
    def uses_bins(self) -> bool:
        return self.mode != "no-obstacles"

    @cached_property
    def uses_enemy(self) -> bool:
        return self.mode != "no-enemies"

    @cached_property
    def has_patience(self) -> bool:
        """The patience component is in the layout (it needs the enemy and standing bits)."""
        return self.patience and self.uses_enemy and self.standing

    @cached_property
    def has_contact(self) -> bool:
        """The contact component is in the layout (it belongs to the obstacles: modes with bins)."""
        return self.contact and self.uses_bins

    @cached_property
    def standing_index(self) -> int:
        """Index of the standing bit (layouts that have it)."""
        return self.n_bins * self.uses_bins + int(self.uses_enemy)

    @cached_property
    def patience_index(self) -> int:
        """Index of the patience component, after the standing bit (layouts that have it)."""
        return self.standing_index + 1

    @cached_property
    def contact_index(self) -> int:
        """Index of the contact component, the last (layouts that have it)."""
        return self.standing_index + int(self.standing) + int(self.has_patience)

    @cached_property
    def dim(self) -> int:
        """Length D of the state vector in this mode."""
        return self.contact_index + int(self.has_contact)

    @cached_property
    def enemy_index(self) -> int:
        """Index of the enemy bit in the state vector (layouts that use it)."""
        return self.n_bins * self.uses_bins

    @property
    def names(self) -> list[str]:
        """A label per state component: "bin r{ring}s{sector}" and "enemy"."""
        out = []
        if self.uses_bins:
            out += [f"bin r{r}s{s}" for r in range(self.rings) for s in range(self.sectors)]
        if self.uses_enemy:
            out.append("enemy")
        if self.standing:
            out.append("standing")
        if self.has_patience:
            out.append("patience")
        if self.has_contact:
            out.append("contact")
        return out

    @property
    def bin_radii(self) -> np.ndarray:
        """(R,) mid radius in meters of each ring."""
        e = np.asarray(self.ring_edges)
        return 0.5 * (e[:-1] + e[1:])

    @property
    def bin_angles(self) -> np.ndarray:
        """(S,) sector centre angle in radians relative to the agent's heading."""
        return 2.0 * np.pi * np.arange(self.sectors) / self.sectors

    @cached_property
    def outer_bin_radius(self) -> float:
        """The largest distance in meters from the agent to a bin centre (the outer ring's)."""
        return float(self.bin_radii[-1])

    @cached_property
    def _bin_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """(R*S,) r cos(phi) and r sin(phi) of every bin: constants of the layout, computed once
        (the state is evaluated for every decision)."""
        r = np.repeat(self.bin_radii, self.sectors)
        phi = np.tile(self.bin_angles, self.rings)
        return r * np.cos(phi), r * np.sin(phi)

    def bin_xz(self, positions: np.ndarray, headings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World x and z (..., R*S) of the bin centres of agents at positions (..., 2), headings."""
        positions = np.asarray(positions, dtype=float)
        h = np.asarray(headings, dtype=float)[..., None]
        sh, ch = np.sin(h), np.cos(h)
        rc, rs = self._bin_offsets
        # (sin(h + phi), cos(h + phi)) by the angle sums, so no trigonometry per bin.
        x = positions[..., 0, None] + sh * rc + ch * rs
        return x, positions[..., 1, None] + ch * rc - sh * rs

    def bin_centers(self, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """(..., R*S, 2) world bin centres of agents at positions (..., 2) with headings (...)."""
        return np.stack(self.bin_xz(positions, headings), axis=-1)


# Up to this many (agent, crate) pairs every bin is tested against every crate at once: for the
# few agents of a run-time decision that is a dozen numpy calls, where selecting the crates near
# each agent first costs more calls than it saves.
_DENSE_PAIRS = 64


# Up to this many (place, crate) pairs decision_states tests the places of both times side by
# side, culling the crates far from them first.
_SIDE_BY_SIDE_PAIRS = 256


def _inside(bx: np.ndarray, bz: np.ndarray, crates) -> np.ndarray:
    """(..., B, C) bool: bin centre (bx, bz) (..., B) inside crate c, every pair at once."""
    frame = box_frame(crates)
    dx = bx[..., None] - crates.centers[:, 0]
    dz = bz[..., None] - crates.centers[:, 1]
    inside = np.abs(dx * frame.cos - dz * frame.sin) <= crates.halves[:, 0]
    inside &= np.abs(dx * frame.sin + dz * frame.cos) <= crates.halves[:, 1]
    return inside


def occupancy(spec: StateSpec, snapshot, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """(..., R*S) bool: bin centre inside a crate, agents at positions (..., 2), headings (...)."""
    positions = np.asarray(positions, dtype=float)
    bx, bz = spec.bin_xz(positions, headings)  # (..., B)
    crates = snapshot.crates
    if crates.n == 0:
        return np.zeros(bx.shape, dtype=bool)
    if (bx.size // bx.shape[-1]) * crates.n <= _DENSE_PAIRS:
        return _inside(bx, bz, crates).any(axis=-1)
    out = np.zeros(bx.shape, dtype=bool)
    flat_p = positions.reshape(-1, 2)
    bx, bz = bx.reshape(len(flat_p), -1), bz.reshape(len(flat_p), -1)
    flat_o = out.reshape(len(flat_p), -1)
    # Only crates within the outer bin radius of an agent can hold its bin centres: test those
    # (agent, crate) pairs, one crate at a time (crates are few, agents many).
    near = point_box_distance(flat_p, crates) <= spec.bin_radii[-1]  # (A, C)
    cos, sin = np.cos(crates.headings), np.sin(crates.headings)
    for c in np.flatnonzero(near.any(axis=0)):
        idx = np.flatnonzero(near[:, c])
        dx = bx[idx] - crates.centers[c, 0]
        dz = bz[idx] - crates.centers[c, 1]
        inside = np.abs(dx * cos[c] - dz * sin[c]) <= crates.halves[c, 0]
        inside &= np.abs(dx * sin[c] + dz * cos[c]) <= crates.halves[c, 1]
        flat_o[idx] |= inside
    return out


def _assemble(spec: StateSpec, snapshot, positions, headings, enemy_bit, standing) -> np.ndarray:
    """The state vectors (..., D): occupancy bins, the enemy bit, the standing bit and the contact
    component, in one array."""
    out = np.zeros(np.shape(positions)[:-1] + (spec.dim,))
    if spec.uses_bins:
        out[..., : spec.n_bins] = occupancy(spec, snapshot, positions, headings)
    if spec.uses_enemy:
        out[..., spec.enemy_index] = enemy_bit
    _set_standing(spec, out, standing)
    if spec.has_contact:
        out[..., spec.contact_index] = intersects(snapshot, positions)
    return out


def alert(snapshot, memory) -> np.ndarray:
    """(...) bool: the remembered enemy `memory` ((...) int, -1 = none) is present in `snapshot`
    (the agent knows an enemy is about; the look-ahead does not change presence)."""
    memory = np.asarray(memory)
    if snapshot.n_enemies == 0:
        return np.zeros(memory.shape, dtype=bool)
    return (memory >= 0) & snapshot.enemy_present[np.maximum(memory, 0)]


def set_patience(spec: StateSpec, out: np.ndarray, alerted, standing) -> None:
    """Fill the patience component of states `out` (..., D) in place: `alerted` (...) bool
    (`alert`), `standing` (...) bool, and the state's own enemy bit 0."""
    if spec.has_patience:
        hidden = out[..., spec.enemy_index] == 0
        out[..., spec.patience_index] = alerted & np.asarray(standing, dtype=bool) & hidden


def _set_standing(spec: StateSpec, out: np.ndarray, standing) -> None:
    if spec.standing:
        if standing is None:
            raise ConfigError("this state layout has a standing bit: pass standing=")
        out[..., spec.standing_index] = standing


def current_state(
    spec: StateSpec,
    snapshot,
    positions: np.ndarray,
    headings: np.ndarray,
    standing: np.ndarray | bool | None = None,
    memory: np.ndarray | None = None,
) -> np.ndarray:
    """s_t (..., D): bins around agents at positions (..., 2), headings (...), the enemy bit, and
    (when the layout has them) the standing bit `standing` (...) bool, the contact component and,
    given the agents' `memory` ((...) int, control.world.sight.nearest_seen_enemy), patience."""
    positions = np.asarray(positions, dtype=float)
    bit = enemy_sees(snapshot, positions).any(axis=-1) if spec.uses_enemy else None
    out = _assemble(spec, snapshot, positions, headings, bit, standing)
    if memory is not None and spec.has_patience:
        set_patience(spec, out, alert(snapshot, memory), standing)
    return out


def predicted_state(
    spec: StateSpec,
    ahead,
    positions: np.ndarray,
    headings: np.ndarray,
    last_seen: np.ndarray | int = -1,
    *,
    enemies: str = "last-seen",
    standing: np.ndarray | bool | None = None,
    travelled: np.ndarray | None = None,
) -> np.ndarray:
    """s_{t+1} (..., D) of agents predicted at positions (..., 2) with headings (...); `standing`
    (...) bool: the alternative stands at the look-ahead (layouts with the standing bit);
    `travelled` (...) m: how far each predicted place is from the agent (layouts with a sight
    spread).

    `ahead` is the current snapshot extrapolated over the look-ahead
    (`snapshot.extrapolate(horizon)`). The enemy bit tests sight from the agent's remembered
    enemy `last_seen` ((...) int, -1 = none) at its predicted place, as in the paper;
    enemies="all" tests every present enemy instead.
    """
    positions = np.asarray(positions, dtype=float)
    bit = None
    if spec.uses_enemy:
        margin = spec.margin(travelled)
        if enemies == "all":
            flat = positions.reshape(-1, 2)
            wide = np.broadcast_to(margin, positions.shape[:-1]).reshape(-1)
            bit = np.zeros(len(flat), dtype=bool)
            for e in range(ahead.n_enemies):
                bit |= one_enemy_sees(ahead, e, flat, wide)
            bit = bit.reshape(positions.shape[:-1])
        elif enemies == "last-seen":
            bit = enemy_sees_one(ahead, positions, last_seen, margin)
        else:
            raise ConfigError(
                f"predicted_state: enemies must be 'last-seen' or 'all', got {enemies!r}"
            )
    return _assemble(spec, ahead, positions, headings, bit, standing)


def _bins_near(
    spec: StateSpec,
    frame,
    keep: np.ndarray,
    c: int,
    places: np.ndarray,
    headings: np.ndarray,
    s_now: np.ndarray,
    s_next: np.ndarray,
) -> None:
    """decision_states' bins of the m agents then n predictions at places (m + n, 2), headings
    (m + n,), side by side, against the crates `keep` (K,) of `frame` (BoxFrame of the crates now
    then ahead; the first c of keep are crates of now); filled into s_now (m, D) and s_next
    (n, D) in place."""
    m, b = len(s_now), spec.n_bins
    bx, bz = spec.bin_xz(places, headings)
    # Crates first, (K, m + n, B): the same numbers as _inside's, with the reductions over crates
    # running along rows (a third of the time of reducing a short last axis).
    cx, cz, cos, sin, hx, hz = _columns(frame, keep)
    dx, dz = bx - cx, bz - cz
    inside = np.abs(dx * cos - dz * sin) <= hx
    inside &= np.abs(dx * sin + dz * cos) <= hz
    s_now[:, :b] = inside[:c, :m].any(axis=0)
    s_next[:, :b] = inside[c:, m:].any(axis=0)


def _contact_near(
    spec: StateSpec,
    radius: float,
    frame,
    keep: np.ndarray,
    c: int,
    places: np.ndarray,
    s_now: np.ndarray,
    s_next: np.ndarray,
) -> None:
    """decision_states' contact component (agent radius `radius` m; the numbers of
    control.world.geometry.discs_hit_boxes), as `_bins_near` for the bins."""
    m = len(s_now)
    cx, cz, cos, sin, hx, hz = _columns(frame, keep)[..., 0]  # (K, 1) each
    dx, dz = places[:, 0] - cx, places[:, 1] - cz  # (K, m + n)
    qx = np.maximum(np.abs(dx * cos - dz * sin) - hx, 0.0)
    qz = np.maximum(np.abs(dx * sin + dz * cos) - hz, 0.0)
    touch = qx * qx + qz * qz <= radius * radius
    s_now[:, spec.contact_index] = touch[:c, :m].any(axis=0)
    s_next[:, spec.contact_index] = touch[c:, m:].any(axis=0)


def _columns(frame, keep: np.ndarray) -> np.ndarray:
    """(6, K, 1, 1) BoxFrame.columns of the boxes `keep` (K,)."""
    return frame.columns if len(keep) == frame.columns.shape[1] else frame.columns[:, keep]


def decision_states(
    spec: StateSpec,
    snapshot,
    ahead,
    positions: np.ndarray,
    headings: np.ndarray,
    future_positions: np.ndarray,
    future_headings: np.ndarray,
    last_seen: np.ndarray,
    standing: tuple[np.ndarray, np.ndarray] | None = None,
    travelled: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The states of one decision: s_t (m, D) of agents at positions (m, 2), headings (m,) in
    `snapshot`, and s_{t+1} (n, D) of predicted places future_positions (n, 2), future_headings
    (n,) in `ahead` (`snapshot.extrapolate(horizon)`) with remembered enemies last_seen (n,);
    standing: the standing bits (m,) now and (n,) ahead, for layouts with the standing bit;
    travelled (n,) m: as for `predicted_state`.

    The same numbers as `current_state` and `predicted_state` (last-seen enemies); for the few
    agents of a run-time decision the bins of both are tested in one pass over the crates of both
    snapshots side by side (which halves the numpy calls of the largest part of a decision), and
    only against the crates near enough to hold a bin centre (most decisions have none)."""
    m, n, c = len(positions), len(future_positions), snapshot.crates.n
    if not spec.uses_bins or c == 0 or (m + n) * c > _SIDE_BY_SIDE_PAIRS:
        now, ahead_bits = (None, None) if standing is None else standing
        return (
            current_state(spec, snapshot, positions, headings, now),
            predicted_state(
                spec,
                ahead,
                future_positions,
                future_headings,
                last_seen,
                standing=ahead_bits,
                travelled=travelled,
            ),
        )
    s_now, s_next = np.zeros((m, spec.dim)), np.zeros((n, spec.dim))
    places = np.concatenate([positions, future_positions])
    frame = box_frame(joined_boxes(snapshot.crates, ahead.crates))
    # A crate can hold a bin centre of a place only within the outer bins' radius plus its reach
    # of it, and touch the agent's disc only within the agent's radius plus its reach: most
    # decisions have no crate that near, the rest a few, and the crates left out change no
    # answer. (Tested against the places of both times: fewer left out, one call less.)
    cx, cz = frame.centres  # (2C, 1)
    dist = np.hypot(places[:, 0] - cx, places[:, 1] - cz)  # (2C, m + n)
    keep = (dist <= frame.reach + spec.outer_bin_radius).any(axis=1).nonzero()[0]
    if len(keep):
        turned = np.concatenate([headings, future_headings])
        _bins_near(spec, frame, keep, keep.searchsorted(c), places, turned, s_now, s_next)
    if spec.has_contact:
        r = snapshot.agent_radius
        keep = (dist <= frame.reach + r).any(axis=1).nonzero()[0]
        if len(keep):
            _contact_near(spec, r, frame, keep, keep.searchsorted(c), places, s_now, s_next)
    if spec.uses_enemy:
        bit = np.zeros(m, dtype=bool)
        for e in range(snapshot.n_enemies):  # as enemy_sees(...).any(axis=-1), an enemy at a time
            bit |= one_enemy_sees(snapshot, e, positions)
        s_now[:, spec.enemy_index] = bit
        s_next[:, spec.enemy_index] = enemy_sees_one(
            ahead, future_positions, last_seen, spec.margin(travelled)
        )
    if spec.standing:
        _set_standing(spec, s_now, None if standing is None else standing[0])
        _set_standing(spec, s_next, None if standing is None else standing[1])
    return s_now, s_next
