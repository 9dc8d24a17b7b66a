"""potnav: the application layer (CLI, plots, pipeline). It holds no algorithm."""

__version__ = "0.1.0"
