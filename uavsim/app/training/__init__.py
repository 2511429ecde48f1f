"""Training runs: the flags and config files of ``uavsim train`` turned into an agent, an env and
``agents.train`` (``runs``), and what a config file or a run's config.json sets (``config``).
"""
