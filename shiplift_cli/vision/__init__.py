"""Vision: synthetic RGB-D rendering, datasets, the brick detector and pose estimation."""
