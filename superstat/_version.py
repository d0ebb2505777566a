"""The package version (one place, read by the root package and the planner's memo)."""

__version__ = "0.1.0"
