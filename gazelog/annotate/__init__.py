"""Gaze events, the scene model and automatic and imported gaze-cue labels of world-video frames."""
