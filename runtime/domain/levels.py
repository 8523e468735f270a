"""The evaluation levels and what adapting means in them: the knowledge every MAPE stage shares.

Levels a and b are the reactive baseline (no analyzers, no planner); in c and d the loop adapts. Analyzers,
planner and executor all read these, so they live below all three rather than in any one of them.
"""

from __future__ import annotations

__all__ = ["ADAPTABLE", "ADAPTIVE_LEVELS"]

#: Levels in which the loop adapts (analyzers and planner run).
ADAPTIVE_LEVELS = ("c", "d")
#: Failures the loop adapts to in those levels; anywhere else they end the mission.
ADAPTABLE = ("obstacle-ahead", "no-progress")
