"""utm-thetastar: Theta* and Lazy Theta* planners for utm-toolkit (an entry-point plugin)."""

from __future__ import annotations

__version__ = "0.1.0"

from .planner import LazyThetaStar, ThetaStar

__all__ = ["LazyThetaStar", "ThetaStar", "__version__"]
