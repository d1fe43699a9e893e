"""rfnoc: neighbouring optimal control of a differential-drive robot with range-limited RF sensing."""

__version__ = "0.1.0"
