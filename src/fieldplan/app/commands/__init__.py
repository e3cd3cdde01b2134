"""The ``fieldplan`` commands, one module each: ``add_parser(subparsers, parents)`` registers the
command's options and help, ``run(args)`` runs it and returns the exit status."""
