"""Path generation (thesis 6.1), speed assignment (6.3) and maneuvering guidance (6.2)."""
