"""The `pipeline` command: one subcommand per stage, artifacts on disk, plots."""
