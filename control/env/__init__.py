"""The hostile world as Gymnasium environments (needs the `rl` extra: pip install "skulk[rl]").

    import gymnasium, control.env
    env = gymnasium.make("skulk/HostileWorld-v0")      # synthetic clips' graph, random scenarios
    obs, info = env.reset(seed=0)
    obs, r, terminated, truncated, info = env.step(env.action_space.sample(mask=obs["action_mask"]))

An action is the choice among the alternatives at the agent's branch point of the motion graph
(`Discrete(K)`, K = the graph's largest out-degree; nodes with fewer out-edges pad the rest, and
a padding slot is an error). `step` applies it and plays frames until the agent reaches its next
branch point or the episode's max_frames; the reward is Eq. 1 summed over the frames played.
`terminated` is always False: the task has no terminal state (Eq. 1 keeps counting at the
target, where an enemy can still see the agent); `truncated` is True after max_frames, and
info["arrived"] tells when the root is within 0.5 m of the target.

Observation (spaces.Dict; K alternatives, D state components of the layout `spec`):
    "state"        (D,)   float32 0/1, s_t (control.agent.state)
    "alternatives" (K, D) float32 0/1, s_{t+1} predicted at the look-ahead of each alternative
                          (along its annotated way; the spec's extra continuations are not observed)
    "distance"     (K,)   float32 m from each predicted position to the current waypoint, clipped
                          to max_distance (1 km)
    "action_mask"  (K,)   int8 (MultiBinary), which alternatives exist; the other slots of
                          "alternatives" and "distance" are 0, and all are 0 once the episode ended
    "frame"        (1,)   int64, frames played in this episode
The mask is also info["action_mask"] and `env.action_masks()` (bool, sb3-contrib's MaskablePPO).

`HostileWorldVectorEnv(num_envs, ...)` (or gymnasium.make_vec(ID, num_envs=N)): N agents on
their own clocks, next-step autoreset; see control.env.vector. `render_mode="rgb_array"` gives
pipeline.plots.world's top view as an (H, W, 3) uint8 array (pipeline is imported only then).

Registered on import as "skulk/HostileWorld-v0"; without importing this module first,
gymnasium.make("control.env:skulk/HostileWorld-v0") imports it (Gymnasium >= 1.0 has no plugin
entry points).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # the rest of skulk runs without it
    raise ImportError(
        'control.env needs gymnasium: pip install "skulk[rl]" (or "gymnasium>=1.0")'
    ) from exc

from .core import AgentEpisode, default_graph
from .single import HostileWorldEnv
from .vector import HostileWorldVectorEnv

ENV_ID = "skulk/HostileWorld-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="control.env.single:HostileWorldEnv",
        vector_entry_point="control.env.vector:HostileWorldVectorEnv",
    )

__all__ = ["ENV_ID", "AgentEpisode", "HostileWorldEnv", "HostileWorldVectorEnv", "default_graph"]
