"""The version of shoal (one place: the package, the results and the build read it)."""

__version__ = "0.4.0"
