"""Reading a TOML settings file (run configs, grids): one paragraph naming the file on any error.

TOML forbids a byte-order mark; editors on Windows add one, and tomllib then reports an
"Invalid statement" at line 1, column 1 that names nothing. This reader says what it is.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from vheval.errors import ConfigError

__all__ = ["parse_toml", "read_toml"]

_BOM = b"\xef\xbb\xbf"


def read_toml(path: str | Path, *, what: str = "config file") -> dict[str, Any]:
    """The parsed document of TOML file ``path``.

    Raises:
        ConfigError: the file is missing or unreadable, starts with a UTF-8 BOM, is not UTF-8
            or not valid TOML (named as ``what`` and its path).
    """
    file = Path(path).expanduser()
    try:
        raw = file.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{what} {file} does not exist") from None
    except OSError as exc:
        raise ConfigError(f"{what} {file} cannot be read: {exc.strerror or exc}") from None
    return parse_toml(raw, file, what=what)


def parse_toml(raw: bytes, file: str | Path, *, what: str = "config file") -> dict[str, Any]:
    """The parsed document of the bytes ``raw`` of TOML file ``file`` (errors as
    :func:`read_toml`)."""
    if raw.startswith(_BOM):
        raise ConfigError(f"{what} {file} starts with a UTF-8 byte-order mark (BOM, bytes EF BB "
                          "BF), which TOML does not allow",
                          hint=f"save it as UTF-8 without a BOM (sed -i '1s/^\\xEF\\xBB\\xBF//' "
                               f"{file})")
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {file} is not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {file} is not valid TOML: {exc}") from None
