"""The simulation: agents in lock step over the motion graph in one world, choices, rollouts."""
