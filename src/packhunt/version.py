"""The package's version: a leaf module, so that checkpoints and exports can stamp it without importing
``packhunt/__init__`` (and everything that imports)."""

__version__ = "0.1.0"
