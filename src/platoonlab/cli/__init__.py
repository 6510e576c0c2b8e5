"""The ``platoonlab`` command line."""

from platoonlab.cli._main import main

__all__ = ["main", "run"]


def run() -> None:
    """Console-script entry point."""
    import sys

    sys.exit(main())
