"""Supervisory system (thesis ch. 5): mission, risk and control-mode managers as a statechart; not yet implemented."""
