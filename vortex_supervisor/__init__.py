"""Supervisory system (thesis ch. 5). For now `waypoint_source` stands in for the mission, risk and control-mode managers (a statechart, the next issue)."""
