"""daa: Dual-Action and Attention for gaze-attended dual-arm fine manipulation."""

__version__ = "0.1.0"
