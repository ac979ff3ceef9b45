"""fw-offboard: runway take-off and landing of a small fixed-wing with the unified controller.

The Python API (`fw_offboard.api`): ``simulate(config_or_overrides) -> Flight`` and
``load_flight(path) -> Flight``; imported on first use, so ``import fw_offboard`` stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"
__all__ = ["Flight", "load_flight", "simulate"]

if TYPE_CHECKING:
    from fw_offboard.api import Flight, load_flight, simulate


def __getattr__(name: str) -> Any:
    """The API names, imported from `fw_offboard.api` when first asked for."""
    if name in __all__:
        from fw_offboard import api

        return getattr(api, name)
    raise AttributeError(f"module 'fw_offboard' has no attribute {name!r}")
