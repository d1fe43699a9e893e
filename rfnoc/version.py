"""rfnoc's version: a leaf every module may import (``rfnoc/__init__`` would import the package's front)."""

__version__ = "0.1.0"
