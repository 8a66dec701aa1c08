"""Scripted user input for the live session: timed `Event`s on the session clock, TOML or JSON.

    events = load_script("events.toml")   # sorted by time; ConfigError names file, entry, problem
    session.schedule(events)               # control.live.session.LiveSession

An event applies at the start of the first frame at or after its time. Script format (times in
seconds, lengths in meters):

    [[events]]
    t = 1.0
    action = "block"          # move | block | target | pause | resume | toggle-pause | restart
    crate = 0                 #   | scene;  crate: index or name (move, block)
    ahead = 3.0               # block: meters along the agent's current path
    duration = 0.3            # move, block: seconds the crate slides (0 = jump)
    # to = [x, z]             # move, target: where
    # scene = "hide"          # scene: shipped name or TOML path

A JSON script is the same list of tables: `[{"t": 1.0, "action": "block", "crate": 0}, ...]` or
`{"events": [...]}`.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

from mocap.errors import ConfigError

ACTIONS = ("move", "block", "target", "pause", "resume", "toggle-pause", "restart", "scene")
DEFAULT_AHEAD = 3.0  # m along the path where a `block` lands a crate


@dataclass(frozen=True)
class Event:
    """A timed user action on the session clock t (s); see the module docstring for the fields."""

    t: float
    action: str
    crate: int | str | None = None
    to: tuple[float, float] | None = None
    duration: float = 0.0
    ahead: float = DEFAULT_AHEAD
    scene: str | None = None

    def __post_init__(self):
        if self.action not in ACTIONS:
            raise ConfigError(
                f"event action must be one of {', '.join(ACTIONS)}, got {self.action!r}"
            )
        if not (math.isfinite(self.t) and self.t >= 0):
            raise ConfigError(f"event time must be a number of seconds >= 0, got {self.t}")
        if self.action in ("move", "block") and self.crate is None:
            raise ConfigError(f"a {self.action} event needs a crate (index or name)")
        if self.action in ("move", "target") and self.to is None:
            raise ConfigError(f"a {self.action} event needs to = [x, z]")
        if self.action == "scene" and not self.scene:
            raise ConfigError("a scene event needs scene = NAME")
        if not (math.isfinite(self.duration) and self.duration >= 0):
            raise ConfigError(f"event duration must be >= 0 s, got {self.duration}")
        if not (math.isfinite(self.ahead) and self.ahead > 0):
            raise ConfigError(f"event ahead must be > 0 m, got {self.ahead}")


_EVENT_KEYS = {"t", "action", "crate", "to", "duration", "ahead", "scene"}


def parse_events(items, source: str = "<script>") -> list[Event]:
    """Events from a list of dicts (parsed TOML / JSON), sorted by time; ConfigError names the
    source file, the entry and the problem."""
    if isinstance(items, dict):
        if set(items) != {"events"}:
            extra = sorted(set(items) - {"events"}) or ["events"]
            raise ConfigError(
                f"{source}: expected a list of events under 'events', got {extra[0]!r}"
            )
        items = items["events"]
    if not isinstance(items, list):
        raise ConfigError(f"{source}: expected a list of events")
    out = []
    for i, item in enumerate(items):
        where = f"{source}: events[{i}]"
        if not isinstance(item, dict):
            raise ConfigError(f"{where}: expected a table, got {item!r}")
        extra = sorted(set(item) - _EVENT_KEYS)
        if extra:
            raise ConfigError(f"{where}: unknown key {extra[0]!r}")
        kw = dict(item)
        for key in ("t", "duration", "ahead"):
            if key in kw and (isinstance(kw[key], bool) or not isinstance(kw[key], int | float)):
                raise ConfigError(f"{where}.{key}: expected a number, got {kw[key]!r}")
        if "t" not in kw:
            raise ConfigError(f"{where}.t: missing")
        if "action" not in kw or not isinstance(kw["action"], str):
            raise ConfigError(f"{where}.action: expected one of {', '.join(ACTIONS)}")
        if "to" in kw:
            to = kw["to"]
            ok = isinstance(to, list) and len(to) == 2
            ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in to)
            if not ok or not all(math.isfinite(v) for v in to):
                raise ConfigError(f"{where}.to: expected [x, z] numbers, got {to!r}")
            kw["to"] = (float(to[0]), float(to[1]))
        crate = kw.get("crate")
        if crate is not None and (isinstance(crate, bool) or not isinstance(crate, int | str)):
            raise ConfigError(f"{where}.crate: expected an index or a name, got {crate!r}")
        try:
            out.append(
                Event(
                    **{
                        k: (float(v) if k in ("t", "duration", "ahead") else v)
                        for k, v in kw.items()
                    }
                )
            )
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    return sorted(out, key=lambda e: e.t)


def load_script(path: str | os.PathLike) -> list[Event]:
    """Timed events from a .toml ([[events]] tables) or .json file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such script file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}: not valid JSON ({exc.msg}, line {exc.lineno})") from None
    elif path.suffix.lower() == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({str(exc).splitlines()[0]})") from None
        data = {"events": data.get("events", [])} if set(data) <= {"events"} else data
    else:
        raise ConfigError(f"{path}: a script must be a .toml or .json file")
    return parse_events(data, path.name)
