"""coordsim: declarative block-diagram co-simulation for the hierarchical coordination of systems."""

__version__ = "0.1.0"
