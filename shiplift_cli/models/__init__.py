"""The shipped brick detector: ``bricks.onnx`` (deployment), ``bricks.safetensors`` (torch
checkpoint, same weights) and ``MODEL_CARD.md`` (how it was made, what it scores)."""
