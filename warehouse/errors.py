"""The one exception type that reaches a user: its message is a single clear sentence."""


class UserError(Exception):
    """Bad input or a refused operation; the CLI prints ``str(err)`` and exits non-zero."""
