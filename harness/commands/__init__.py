"""Command-line subcommands of ``uav-harness`` (one module each: ``add_arguments(parser)`` and ``run(args)``)."""
