"""Paper 001's learning space robot: its environments and learning experiments."""
