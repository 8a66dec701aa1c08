"""The hostile world and the learned controller.

Scenes, planner, state, reward, value function, interpolator, training, evaluation.
"""
