"""Evaluation: rollouts of policies in task envs, scores and media."""
