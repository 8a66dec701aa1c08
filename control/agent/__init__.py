"""The agent: its state layout and states, the goodness of Eq. 2, the interpolator of Eq. 3-4."""
