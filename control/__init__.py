"""The hostile world and the learned controller: scenes, planner, state, reward, training, evaluation."""
