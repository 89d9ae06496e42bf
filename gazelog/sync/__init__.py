"""Clock synchronisation: clock models from recorded anchors, refined from head and world-camera motion."""
