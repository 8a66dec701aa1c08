"""One module per subcommand.

Each has HELP, EXAMPLE, add_arguments(parser) and run(args) -> int.
"""
