"""attjax's version, read by the package and by what records provenance (a sweep's files)."""

__version__ = "0.1.0"
