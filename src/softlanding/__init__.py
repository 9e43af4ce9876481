"""softlanding: soft-landing control of short-stroke single-coil reluctance actuators."""

__version__ = "0.1.0"
