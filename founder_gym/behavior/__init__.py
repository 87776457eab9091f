"""Stage 3 of FOUNDER: goal-conditioned behaviour learning in imagination.

``config`` (presets) -> ``networks`` (actor, two-hot critic, return utilities) ->
``learner`` (one actor-critic update in imagination, FOUNDER's and the ablation's rewards)
-> ``train`` (resumable training for one goal) -> ``policy`` (acting in a real env by
filtering the world-model state, goal re-selected every 8 steps).
"""
