"""Privileged experts: policies that perform a task from the simulator state, for recording
the expert parts of the offline datasets (never used by FOUNDER itself).

- :mod:`.config`: the training settings (:class:`ExpertConfig`) and per-task step budgets.
- :mod:`.sac`: soft actor-critic on the state vector (actor, critic ensemble, update).
- :mod:`.replay`: the replay buffer, saved in append-only chunks so a run resumes after kill -9.
- :mod:`.train`: the resumable training run (no rendering), with checkpoints along the way.
- :mod:`.store`: expert files (safetensors + JSON) and the shipped experts.
- :mod:`.scripted_kitchen`, :mod:`.scripted_crafter`: controllers from privileged state.
- :mod:`.evaluate`: an expert scored with the task's ground-truth reward.
"""
