"""Implementations of the ``manip`` subcommands (argument parsing lives in manip.cli)."""
