"""Model-free baselines with VLM rewards (paper appendix "Model-Free Baselines" and
"Implementation of MineCLIP-IQL"): offline TD3 (and TD3+BC) from pixels with a frame stack
of 3, on stable-baselines3, and offline IQL on VLM clip embeddings with the
prompt-probability reward."""
