"""Subcommands of ``morphoarms``: one module each, with ``register(subparsers)``."""
