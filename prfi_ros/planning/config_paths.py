"""Find bundled configuration files (``config/scenes/*.yaml``, ``config/radio/*.yaml``).

Looked up in order: the directory in ``PRFI_CONFIG_DIR``, the source tree's ``config/``
(next to the ``prfi_ros`` package), and ``<prefix>/share/prfi_ros/config`` of an installed
package.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

from prfi_ros.planning.errors import ConfigError


def config_dirs() -> list[Path]:
    """Candidate ``config`` directories, most specific first."""
    dirs = []
    if os.environ.get("PRFI_CONFIG_DIR"):
        dirs.append(Path(os.environ["PRFI_CONFIG_DIR"]))
    dirs.append(Path(__file__).resolve().parents[2] / "config")
    dirs.append(Path(sys.prefix) / "share" / "prfi_ros" / "config")
    return dirs


def resolve_config_file(name_or_path: str | Path, kind: str) -> Path:
    """Return the file ``name_or_path`` names: an existing path, or a bundled ``kind`` name.

    ``kind`` is ``"scenes"`` or ``"radio"``; ``"paper"`` finds ``config/radio/paper.yaml``.
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    if path.suffix == "" and path.name == str(name_or_path):
        for d in config_dirs():
            candidate = d / kind / f"{path.name}.yaml"
            if candidate.is_file():
                return candidate
    raise ConfigError(str(name_or_path), f"no such file, and no bundled {kind} entry of that name")


def read_config_yaml(name_or_path: str | Path, kind: str) -> tuple[Any, Path]:
    """Parse the YAML file ``name_or_path`` names (see :func:`resolve_config_file`).

    Returns the parsed data (``{}`` for an empty file) and the file. A file that cannot be
    read, is not text or is not YAML raises :class:`ConfigError` naming it.
    """
    import yaml

    file = resolve_config_file(name_or_path, kind)
    try:
        data = yaml.safe_load(file.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(str(name_or_path), f"not a text (UTF-8) file: {exc.reason}") from exc
    except OSError as exc:
        raise ConfigError(str(name_or_path), f"cannot read {file}: {exc.strerror or exc}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(str(name_or_path), f"not valid YAML: {exc}") from exc
    return (data if data is not None else {}), file


def yaml_number(value: Any, key: str) -> float:
    """A number from YAML; ConfigError naming ``key`` otherwise.

    Also accepts strings like ``"6.0e9"`` (YAML 1.1 reads an exponent without a sign as text).

    >>> yaml_number("1e3", "r_cc"), yaml_number(5, "x")
    (1000.0, 5.0)
    """
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise ConfigError(key, f"expected a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(key, f"expected a number, got {value!r}")
    return float(value)


def bundled_names(kind: str) -> list[str]:
    """Names of the bundled files of ``kind`` (``"scenes"`` or ``"radio"``)."""
    names: set[str] = set()
    for d in config_dirs():
        if (d / kind).is_dir():
            names.update(p.stem for p in (d / kind).glob("*.yaml"))
    return sorted(names)
