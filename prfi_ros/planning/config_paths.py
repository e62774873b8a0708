"""Find bundled configuration files (``config/scenes/*.yaml``, ``config/radio/*.yaml``).

Looked up in order: the directory in ``PRFI_CONFIG_DIR``, the source tree's ``config/``
(next to the ``prfi_ros`` package), and ``<prefix>/share/prfi_ros/config`` of an installed
package.
"""

from __future__ import annotations

import os
import re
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
    what = {"scenes": "scene", "radio": "radio profile"}.get(kind, kind)
    names = ", ".join(bundled_names(kind)) or "none found"
    raise ConfigError(
        str(name_or_path), f"no such file, and no bundled {what} of that name (bundled: {names})"
    )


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
        raise ConfigError(str(name_or_path), f"not valid YAML{yaml_error_place(exc)}") from exc
    return (data if data is not None else {}), file


#: Longest quoted token of a file an error message may show (characters).
EXCERPT_CHARS = 3
_IDENTIFIER = re.compile(r"[a-z_][a-z0-9_]{0,23}")


def yaml_error_place(exc: Exception) -> str:
    """Where and why YAML parsing failed, without the file's text (PyYAML's message quotes
    the lines around the error): ``" at line 3, column 7: mapping values are not allowed
    here"``; a token the reason quotes is cut to a few characters."""
    mark = getattr(exc, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    problem = getattr(exc, "problem", None)
    if not problem:
        return where
    problem = str(problem).splitlines()[0][:80]
    problem = re.sub(
        r"'([^']*)'",
        lambda m: repr(m.group(1)) if len(m.group(1)) <= EXCERPT_CHARS else "'...'",
        problem,
    )
    return f"{where}: {problem}"


def shown(value: Any) -> str:
    """A value read from a file, as an error message may show it: numbers in full, anything
    else by its kind and size only, so an error never echoes a file's text.

    >>> shown(7.5), shown("root:x:0:0:root:/root:/bin/bash"), shown([1, 2]), shown(None)
    ('7.5', 'text (31 characters)', 'a list of 2 items', 'None')
    """
    if value is None or isinstance(value, bool):
        return repr(value)
    if isinstance(value, int | float):
        text = repr(value)
        return text if len(text) <= 24 else f"a number of {len(text)} digits"
    if isinstance(value, str):
        return f"text ({len(value)} characters)"
    if isinstance(value, dict):
        return f"a mapping of {len(value)} keys"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)} items"
    return f"a {type(value).__name__}"


def key_name(key: Any) -> str:
    """A mapping key read from a file, for error fields: a short lower-case identifier in
    full (``fly_height``, a likely typo), anything else by its size only.

    >>> key_name("fly_height"), key_name("CANARY-7f3a9c_TOKEN")
    ('fly_height', '<a key of 19 characters>')
    """
    text = str(key)
    return text if _IDENTIFIER.fullmatch(text) else f"<a key of {len(text)} characters>"


def kind_of(value: Any) -> str:
    """What a whole parsed file is (never its content): ``"text"``, ``"a list"`` ..."""
    if isinstance(value, str):
        return "text"
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, bool | int | float):
        return "a single number"
    return f"a {type(value).__name__}"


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
            raise ConfigError(key, f"expected a number, got {shown(value)}") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(key, f"expected a number, got {shown(value)}")
    return float(value)


def bundled_names(kind: str) -> list[str]:
    """Names of the bundled files of ``kind`` (``"scenes"`` or ``"radio"``)."""
    names: set[str] = set()
    for d in config_dirs():
        if (d / kind).is_dir():
            names.update(p.stem for p in (d / kind).glob("*.yaml"))
    return sorted(names)
