"""The ground floor every stage stands on (imports nothing else of founder_gym).

``errors`` (the exceptions stages raise), ``stats`` (ranks, Spearman), ``distributions``
(two-hot, symlog), ``media`` (GIFs and video grids), ``checkpoint_io`` (weights and configs
read back with errors that name the file and the key), ``training_state`` (atomic resumable
checkpoints), ``training_loop`` (the one resumable loop every trained stage uses),
``presets`` (one way to pick a named preset) and ``run_layout`` (where a FOUNDER run keeps
each stage).
"""
