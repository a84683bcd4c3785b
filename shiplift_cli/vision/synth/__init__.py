"""Synthetic RGB-D: meshes, textures, scenes and their recipes, the ray-cast renderer, the dataset
writer and the evaluation sets (the imports are in :mod:`shiplift_cli.vision`)."""
