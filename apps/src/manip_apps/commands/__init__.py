"""The ``manip`` subcommands: each module declares its parsers (``add_parsers``) beside their bodies."""
