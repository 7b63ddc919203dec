"""The ``bearing-data`` command line: thin commands over the library's functions."""

from __future__ import annotations

from bearing_data.cli.app import app, main

__all__ = ["app", "main"]
