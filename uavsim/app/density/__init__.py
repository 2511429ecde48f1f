"""The density benchmark (``uavsim maps benchmark``): the held-out suite of generated maps and its
feasibility (``suite``), flying models on it with their own settings (``flying``), and the whole
run with its result files (``benchmark``).
"""
