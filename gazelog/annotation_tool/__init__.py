"""The annotation tool: a local web app to review and label world-video frames (``gazelog annotate``)."""
