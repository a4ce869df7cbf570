"""fgrn_warp: fractal gene regulatory network controllers for ATRON modular robots."""

__version__ = "0.1.0"
