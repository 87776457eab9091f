"""Stage 2 of FOUNDER: grounding VLM embeddings in world-model states.

``config`` (presets) -> ``states`` (encoded dataset rows) -> ``mapping`` (Q(z | e) with an
ensemble of stochastic heads and an embedding autoencoder) and ``distance`` (temporal
distance D(z_t, z_g), two-hot) -> ``train`` (resumable training in the shared loop, held-out
diagnostics). The baselines' own grounding modules (WM-CLIP's reverse map, GenRL's
connector) live with their methods in :mod:`founder_gym.methods`.
"""
