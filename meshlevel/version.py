"""The package's version, on the ground floor: the report, the batch and the CLI read it from here."""

__version__ = "0.1.0"
