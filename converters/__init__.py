"""Source-format converters (Pupil, OptiTrack Motive, VR logs, ROS bags) into gazelog datasets."""
