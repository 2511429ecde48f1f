"""The application layer: the ``uavsim`` commands, and the only code that uses both the
simulator (``uavsim``) and the learning agents (``agents``).

``agents`` (and so torch) is imported inside functions only, so ``import uavsim.app`` and
``uavsim --help`` stay torch-free. Which module holds which command: ``cli.py`` (the
dispatcher), ``train_cmd.py`` (train, evaluate), ``record_cmd.py`` (record, plot, scenario
preview), ``demo_cmd.py`` (demo), ``scenario_cmd.py`` (scenario check), ``sweep_cmd.py``
(sweep); ``runs.py`` builds the env of every command; ``reproduce.py`` and ``diagnose.py`` are
the library behind ``tools/reproduce.py`` and ``tools/diagnose_reward.py``.
"""
