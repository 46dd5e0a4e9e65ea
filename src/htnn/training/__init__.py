"""Training, apart from inference: the SiamFC branch, NanoTrack fine-tuning, the FlyNet and HSTNN baselines.

- :mod:`~htnn.training.config`: each trainer's run config (fields, defaults, command-line help);
- :mod:`~htnn.training.cli`: the ``htnn train`` flags built from those configs;
- :mod:`~htnn.training.scaffold`: what every loop shares (run folder, resume state, log, samplers, device);
- :mod:`~htnn.training.sequences`, :mod:`~htnn.training.pairs`, :mod:`~htnn.training.transforms`,
  :mod:`~htnn.training.losses`, :mod:`~htnn.training.nanotrack_targets`,
  :mod:`~htnn.training.nanotrack_losses`: training data, augmentation and objectives;
- :mod:`~htnn.training.siamfc`, :mod:`~htnn.training.flynet`, :mod:`~htnn.training.hstnn`,
  :mod:`~htnn.training.nanotrack`: the trainers.

Nothing is imported here, so that the command line can read the configs without importing torch.
"""
