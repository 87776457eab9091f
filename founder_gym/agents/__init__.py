"""Agents with stable-baselines3's ``learn``/``predict`` interface (FOUNDER and baselines)."""
