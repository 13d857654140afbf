"""A tracking prior: one policy trained on many clips at once, with the per-clip job's observation, action,
termination and reward, so that a cleanup can start from it (`CleanConfig.init_policy`) instead of random networks.

- `reference_set`: several clips' references one after the other in one `Reference`, each episode kept to its clip.
- `training_set`: the clips a prior learns from (motion files, mirrored and corrupted copies, cut to a length).
- `train`: `train_prior`, the training itself (rsl-rl's PPO through `train.runner`), resumable.
"""
