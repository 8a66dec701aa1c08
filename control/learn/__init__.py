"""Learning the controller (section 5): settings, sample states, checkpoints, training runs."""
