"""The application layer: the ``uavsim`` commands, and the only code that uses both the
simulator (``uavsim``) and the learning agents (``agents``).

``commands/`` holds one thin module per command (parse, call a service, print), dispatched by
``cli.py``; the services they call live in sub-packages named for what they do: ``envs``
(which env a command flies), ``training``, ``evaluation``, ``recording``, ``plots``, ``stats``,
``density`` (the density benchmark), ``zoo`` (the shipped agents), ``editor``, ``sweep``.
``agents`` (and so torch) is imported inside functions only, so ``import uavsim.app`` and
``uavsim --help`` stay torch-free.
"""
