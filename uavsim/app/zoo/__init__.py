"""The shipped agents: finding one by name and reading its card (``catalog``), and flying a
Stable-Baselines3 zip as data (``sb3``).
"""
