"""Configuration dataclasses and presets, run folders and checkpoints, shipped pretrained priors."""
