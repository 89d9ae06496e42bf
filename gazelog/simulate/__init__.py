"""``gazelog simulate``: whole studies written in the devices' own file formats, with ground truth.

Two studies: the handover study of paper 000 (Pupil Core recordings, an OptiTrack Motive CSV,
a rendered world video) and the haptic study of paper 001 (an HTC Vive Pro Eye headset log and
a scene file). Every output folder also holds ``study.toml`` (what was generated, the input of
``gazelog convert study``) and ``truth/`` (what really happened: true clocks, cues, trials).
"""
