"""Scenario-free simulated human models (none at present).

The leader/follower human of the four-workspace room reads the room's state, so it lives with
the room: :mod:`hrclab.scenarios.boxes.human` (moved there by issue 6).
"""

__all__: list[str] = []
