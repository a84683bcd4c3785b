"""Exceptions and warnings that the CLI turns into one clear line.

Every user error (bad option, unreadable or malformed file, unreachable pose, leg out of stroke,
port that does not answer) raises a :class:`ShipliftError` subclass whose message names the input
and the fix. The CLI prints ``error: <message>`` and exits 2; anything else is an internal failure
(exit 1). Library code never prints or exits.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = [
    "ShipliftError",
    "InputError",
    "FileFormatError",
    "LimitError",
    "DeviceError",
    "MissingExtraError",
    "Interrupted",
    "ShipliftWarning",
    "require",
]


class ShipliftError(Exception):
    """A user error: the message names the input and how to fix it (CLI exit code 2)."""

    exit_code = 2


class InputError(ShipliftError, ValueError):
    """A bad argument or option value (Hs <= 0, NaN, wrong shape, ...)."""


class FileFormatError(ShipliftError):
    """A file that is missing, unreadable, of an unknown format or malformed."""


class LimitError(ShipliftError):
    """A request outside a physical limit: stroke, speed, reach, joint limit, singularity."""


class DeviceError(ShipliftError):
    """A device that does not answer, answers garbage, or reports a fault."""


class Interrupted(ShipliftError):
    """Ctrl-C or SIGTERM: the devices were stopped; the message confirms how (exit code 130)."""

    exit_code = 130


class MissingExtraError(ShipliftError, ImportError):
    """An optional dependency group (extra) that is not installed."""


class ShipliftWarning(UserWarning):
    """Something the user should know that does not stop the run (shown in yellow by the CLI)."""


def require(module: str, extra: str) -> ModuleType:
    """Import an optional dependency or raise :class:`MissingExtraError` naming the extra.

    Parameters
    ----------
    module : str
        Importable module name, e.g. ``"cv2"``.
    extra : str
        The shiplift extra that provides it, e.g. ``"vision"``.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        # Ctrl-C while a compiled module initialises: pybind11 reports it as an ImportError
        # ("initialization failed") caused by the KeyboardInterrupt; it is an interrupt, not a
        # missing extra
        if isinstance(exc.__cause__ or exc.__context__, KeyboardInterrupt):
            raise KeyboardInterrupt from None
        raise MissingExtraError(
            f"{module} is not installed ({exc}); install it with: pip install 'shiplift[{extra}]'"
        ) from exc
