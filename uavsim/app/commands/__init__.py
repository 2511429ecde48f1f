"""The ``uavsim`` commands, one module each: parse the flags, call a service, print. Nothing imports a
command module but ``uavsim.app.cli``.
"""


def fail(command: str | None, message: str) -> int:
    """Print ``uavsim COMMAND: error: MESSAGE`` (``uavsim: error: ...`` without a command) on stderr;
    the exit code of bad input, 2."""
    import sys

    print(f"uavsim{' ' + command if command else ''}: error: {message}", file=sys.stderr)
    return 2
