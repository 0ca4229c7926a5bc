"""Evaluation: the dual-action controller, rollouts in the simulator, metrics and reports."""
