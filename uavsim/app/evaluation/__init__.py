"""Evaluation: the batched evaluator and its one-env reference (``batched``), the result file and
its rates (``results``), evaluating a checkpoint, a model or a scripted policy (``checkpoint``),
flying the planner (``planner``), and re-running committed result files (``verify``).
"""
