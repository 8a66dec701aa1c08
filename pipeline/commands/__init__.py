"""One module per subcommand, each with HELP, EXAMPLE, add_arguments(parser) and run(args) -> int."""
