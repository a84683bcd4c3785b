"""Controllers: motion compensation (Fig. 12) and trajectory generation."""
