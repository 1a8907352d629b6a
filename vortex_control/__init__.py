"""Vehicle description, backstepping maneuvering control (6.4), depth control (3.5.4) and thrust allocation."""
