"""The hostile world and the learned controller.

Subpackages, each using only those before it: world (geometry, world model, scenes, scenario
generator, sight, planner, reward), agent (state layout and states, value function, interpolator),
sim (sim graph, choices, simulation, rollouts), learn (training and the controller artifact),
evaluate (start poses, runs, Table 1, BVH export), live (the live session); env wraps the
simulation as Gymnasium environments (needs gymnasium, the `rl` extra; nothing else imports it).
"""
