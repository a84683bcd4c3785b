"""Reading the YAML files of this package (camera_info, recipes): the one loader of ``io``."""

from __future__ import annotations

from ..io._yaml import read_yaml

__all__ = ["read_yaml"]
