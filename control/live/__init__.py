"""The live session: the user moves crates and sets targets while the agent runs (Figure 1)."""
