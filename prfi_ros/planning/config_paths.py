"""Find bundled configuration files (``config/scenes/*.yaml``, ``config/radio/*.yaml``).

Looked up in order: the directory in ``PRFI_CONFIG_DIR``, the source tree's ``config/``
(next to the ``prfi_ros`` package), and ``<prefix>/share/prfi_ros/config`` of an installed
package.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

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


def bundled_names(kind: str) -> list[str]:
    """Names of the bundled files of ``kind`` (``"scenes"`` or ``"radio"``)."""
    names: set[str] = set()
    for d in config_dirs():
        if (d / kind).is_dir():
            names.update(p.stem for p in (d / kind).glob("*.yaml"))
    return sorted(names)
