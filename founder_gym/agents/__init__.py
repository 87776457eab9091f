"""Agents with stable-baselines3's ``learn``/``predict``/``save``/``load`` interface."""

from founder_gym.agents.founder import Founder

__all__ = ["Founder"]
