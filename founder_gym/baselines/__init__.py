"""Model-free baselines with VLM rewards (paper appendix "Model-Free Baselines"): offline TD3
(and TD3+BC) from pixels with a frame stack of 3, on stable-baselines3, and HILP (a Hilbert
representation and latent policy pretrained once per dataset, a task latent per prompt)."""
