"""Reading the YAML files of this package (camera_info, recipes) with one-line errors."""

from __future__ import annotations

from pathlib import Path

from ..errors import FileFormatError


def read_yaml(path, what: str):
    """Parse YAML file ``path``; a missing, unreadable or malformed file is a FileFormatError
    naming it (``what`` says which kind of file was expected, e.g. "camera")."""
    import yaml

    p = Path(path)
    try:
        return yaml.safe_load(p.read_text())
    except FileNotFoundError:
        raise FileFormatError(f"{p}: no such {what} file; check the path") from None
    except IsADirectoryError:
        raise FileFormatError(f"{p}: is a folder, expected a {what} YAML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FileFormatError(f"{p}: cannot be read ({exc})") from None
    except yaml.YAMLError as exc:
        raise FileFormatError(f"{p}: not valid YAML ({str(exc).splitlines()[0]})") from None
