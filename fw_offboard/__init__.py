"""fw-offboard: runway take-off and landing of a small fixed-wing with the unified controller.

The Python API (`fw_offboard.api`, ``docs/api.md``): ``simulate(config_or_overrides) ->
Flight`` and ``load_flight(path) -> Flight``. They are imported on first use, so
``import fw_offboard`` stays light and the package imports no module of its own.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"
__all__ = ["Flight", "load_flight", "simulate"]


def __getattr__(name: str) -> Any:
    """The API names, from `fw_offboard.api` when first asked for."""
    if name in __all__:
        return getattr(importlib.import_module("fw_offboard.api"), name)
    raise AttributeError(f"module 'fw_offboard' has no attribute {name!r}")
