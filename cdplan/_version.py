"""The single place where cdplan's version lives."""

__version__ = "0.1.0"
