"""Model-free baselines with VLM rewards, on stable-baselines3 (paper appendix "Model-Free
Baselines"): offline TD3 (and TD3+BC) from pixels with a frame stack of 3."""
