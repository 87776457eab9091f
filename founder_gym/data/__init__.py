"""Reward-free offline datasets: collection, storage (Minari layout) and sequence sampling."""
