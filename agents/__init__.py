"""Learning algorithms (TD3, MPTD3) for any Gymnasium env with Box observation and action spaces.

Nothing in this package knows about UAVs; the command line (``uavsim.cli``) ties agents to envs.
"""
