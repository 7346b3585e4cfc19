"""Error types of bmh.

Every error raised for bad input names the item, the value and what was expected.
The CLI turns any :class:`BmhError` into one line on stderr and a non-zero exit.
"""

from __future__ import annotations


class BmhError(Exception):
    """Base class of all errors that bmh raises on purpose."""


class ModelDefinitionError(BmhError, ValueError):
    """A model or environment file (TOML) is malformed: unknown/missing key, wrong unit,
    value out of range, inconsistent topology."""


class InputError(BmhError, ValueError):
    """Bad user input other than a model file: a pulse CSV, a CLI option, a signal."""


class SimulationError(BmhError, RuntimeError):
    """The simulation failed numerically (non-finite state, runaway energy)."""
