"""The layout of the agent's state vector (section 4): `StateSpec`, its modes and components.

Bins are log-polar around the agent in its own heading frame (Belongie et al. 2002): `rings`
annuli between radii `ring_edges` m (0.5, 1, 2, 4 m by default) times `sectors` angular sectors;
sector k is centred at angle 2 pi k / sectors from the agent's heading (sector 0 straight ahead,
angles turning like headings, +Z toward +X), at the annulus' mid radius.

The state vector (float64 zeros and ones, D = `StateSpec.dim`) is laid out as `[bins ring-major
(ring 0 sectors 0..S-1, ring 1 ...) | enemy bit | standing bit | patience | contact]`; the reduced
modes of the paper's comparison drop a part: "full" (R*S + 1), "no-obstacles" (1: enemy bit only),
"no-enemies" (R*S). The standing bit, patience and contact components are ours and optional
(docs/design-notes.md); control.agent.state computes the vectors. `StateSpec()` is the paper's
layout, `TRAINING_SPEC` the one the project trains with; `to_dict` / `from_dict` are the one form
every artifact and settings file stores a layout in.
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass, fields, replace
from functools import cached_property

import numpy as np

from mocap.errors import ConfigError

MODES = ("full", "no-obstacles", "no-enemies")
# Rules of the extra continuations an alternative can be judged by (control.sim): at every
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
    I(p) of Eq. 1 there; our addition, in the layouts with bins; False: none); contact_via:
    s_{t+1}'s contact is also 1 when the disc touches a crate at any of contact_via places along
    the way there (evenly spaced in time, against the crates predicted for then; our addition; 0
    tests the predicted place only); aware: the agent
    knows every present enemy, seen or not, and its memory
    (control.world.sight.nearest_seen_enemy) is the nearest present one (our addition; False is
    the paper's last seen enemy); sight_margin and sight_spread: the enemy bit of s_{t+1} is also
    1 when the enemy would see a point sight_margin + sight_spread x (the distance from the agent
    to the predicted place) meters to either side of the predicted place, across its line of
    sight (control.world.sight; our addition, 0 and 0 are the paper's centre point); settle: on
    the final approach (the target itself is the waypoint and within `settle` m) the bins',
    standing bit's and patience's weights are dropped from alpha, so the choice is by the distance
    to the target, the enemy bit and contact: the agent stops at the target and stays there (our
    addition; 0 is the paper's rule); crate_memory: each crate is predicted from its motion
    seen over the last crate_memory s: a crate seen to come back (a slider) turns back at the
    ends of the stretch it was seen on (control.world.model.crates_ahead; our addition; 0 is
    the paper's extrapolation at the current velocity)."""

    mode: str = "full"
    ring_edges: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0)
    sectors: int = 8
    standing: bool = False
    continuations: tuple[str, ...] = ()
    midway: bool = False
    patience: bool = False
    contact: bool = False
    contact_via: int = 0
    aware: bool = False
    sight_margin: float = 0.0
    sight_spread: float = 0.0
    settle: float = 0.0
    crate_memory: float = 0.0

    def __post_init__(self):
        if self.mode not in MODES:
            raise ConfigError(f"state mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        edges = tuple(float(e) for e in self.ring_edges)
        if (
            len(edges) < 2
            or not all(math.isfinite(e) for e in edges)
            or edges[0] < 0
            or any(b <= a for a, b in zip(edges, edges[1:], strict=False))
        ):
            raise ConfigError(
                f"state ring_edges must be >= 2 increasing finite radii >= 0 m, got {edges}"
            )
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
        if not (isinstance(self.contact_via, int | np.integer) and 0 <= self.contact_via <= 64):
            raise ConfigError(
                f"state contact_via must be a whole number of places 0-64, got {self.contact_via!r}"
            )
        object.__setattr__(self, "contact_via", int(self.contact_via))
        object.__setattr__(self, "aware", bool(self.aware))
        for name, unit in (
            ("sight_margin", " m"),
            ("sight_spread", " m per m"),
            ("settle", " m"),
            ("crate_memory", " s"),
        ):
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
        """This layout in another mode (see MODES)."""
        return replace(self, mode=mode)

    def to_dict(self) -> dict:
        """The layout as plain JSON types: one key per field, tuples as lists."""
        return {
            f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
            for f in fields(self)
        }

    @classmethod
    def from_dict(cls, d: dict) -> StateSpec:
        """The layout `to_dict` gave: every field, of its JSON type, and nothing else; values
        checked as by the constructor (ConfigError)."""
        if not isinstance(d, dict):
            raise ConfigError(f"state layout must be an object of fields, got {type(d).__name__}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(d) - set(names), key=str)
        missing = [n for n in names if n not in d]
        if unknown or missing:
            raise ConfigError(
                f"state layout needs exactly the fields {', '.join(names)}"
                + (f"; unknown {', '.join(map(str, unknown))}" if unknown else "")
                + (f"; missing {', '.join(missing)}" if missing else "")
            )
        hints = typing.get_type_hints(cls)
        for n in names:
            if not _json_is(d[n], hints[n]):
                raise ConfigError(f"state {n} must be {_json_name(hints[n])}, got {d[n]!r}")
        return cls(**{n: tuple(d[n]) if isinstance(d[n], list) else d[n] for n in names})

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


def _json_is(value, hint) -> bool:
    """Whether the JSON value is of the field type `hint`: bool, int, float (an int too), str,
    or tuple[X, ...] (a list of X)."""
    if typing.get_origin(hint) is tuple:
        item = typing.get_args(hint)[0]
        return isinstance(value, list) and all(_json_is(v, item) for v in value)
    if hint is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, hint)


def _json_name(hint) -> str:
    """How a message names the field type `hint`."""
    if typing.get_origin(hint) is tuple:
        return "a list of " + {float: "numbers", str: "strings"}[typing.get_args(hint)[0]]
    return {bool: "true or false", int: "a whole number", float: "a number", str: "a string"}[hint]


# The default rings (0.5, 1, 2, 4 m) plus an inner ring 0-0.5 m: its bins (0.25 m from the root)
# fall inside a crate the agent is predicted to touch, so a predicted collision shows in s_{t+1}
# (without it, bins start 0.75 m out and Eq. 2 cannot see one).
RING_EDGES = (0.0, 0.5, 1.0, 2.0, 4.0)

# The layout the project trains with (control.learn.settings.TrainSettings), our additions on
# (docs/design-notes.md).
TRAINING_SPEC = StateSpec(
    ring_edges=RING_EDGES,
    standing=True,
    continuations=CONTINUATIONS,
    midway=True,
    patience=True,
    contact=True,
    contact_via=4,
    aware=True,
    sight_spread=0.2,
    settle=3.0,
    crate_memory=12.0,
)
