"""The hostile world: geometry, crates and enemies over time, scenes, sight, the planner, Eq. 1."""
