"""The ``uavsim`` commands, one module each: parse the flags, call a service, print. Nothing imports a
command module but ``uavsim.app.cli``.
"""
