"""The brick detector: the network, its loss and training, inference (Algorithm 1), metrics and
the YOLO data layout (torch is imported only by the modules that need it)."""
