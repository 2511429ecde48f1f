"""The shipped agents: finding one by name and reading its card (``catalog``), flying a
Stable-Baselines3 zip as data (``sb3``), and exporting an agent as ONNX or such a zip (``export``).
"""
