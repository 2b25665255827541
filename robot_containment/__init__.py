"""Task-space position and containment control of redundant arms with bounded torques."""
