"""The command line's own usage error (raised after parsing, reported as exit 2)."""


class CLIError(Exception):
    """A usage error detected after parsing (bad flag value)."""
