"""fw-offboard: runway take-off and landing of a small fixed-wing with the unified controller."""

__version__ = "0.1.0"
