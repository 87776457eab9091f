"""Model-free baselines with VLM rewards (paper appendix "Model-Free Baselines" and
"Implementation of MineCLIP-IQL"): offline TD3 (and TD3+BC) from pixels with a frame stack
of 3, on stable-baselines3; offline IQL on VLM clip embeddings with the prompt-probability
reward; and HILP (a Hilbert representation and latent policy pretrained once per dataset, a
task latent per prompt)."""
