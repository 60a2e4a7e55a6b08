"""Datasets: what training and evaluation read, in one place below both.

- ``records``: ``EpisodeRecord``, one recorded episode (simulator or bag) as arrays.
- ``sim_dataset``: simulator episode files -> records.
- ``samples``: one training sample from a record (k-frame history, goal, H future actions)
  and ``SampleTiming`` (``model_timing``: the timing of a model configuration).
- ``risk_labels``: the stage 2 label cache (``RiskLabels``); ``risk_build``: labels from the
  depth-fused local map (Risk Trajectory Augmentation, used for bags and ``ea-nav calibrate``);
  ``exact_labels``: labels from the simulator's boxes.
- ``training_set``: batches for both training stages.

``ea_nav_core.train`` (the loop, DAgger, rebuild) and ``ea_nav_core.evaluate`` both import
from here; nothing here imports either of them.
"""
