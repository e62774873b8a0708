"""The layers' arrows point down: the libraries import no ROS and nothing above them."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "prfi_ros"

#: Library packages and what none of their modules may import.
FORBIDDEN = (
    "rclpy",
    "prfi_interfaces",
    "prfi_ros.nodes",
    "prfi_ros.cli",
    *(f"{pkg}_msgs" for pkg in ("std", "nav", "geometry", "sensor", "visualization", "builtin")),
)
LIBRARIES = ("planning", "mission", "experiments", "viz", "recording", "live")


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


#: Library modules outside the packages above: shared by planning/ and mission/.
SHARED_MODULES = ("geodetic.py",)


def _library_modules() -> list[Path]:
    shared = [PACKAGE / name for name in SHARED_MODULES]
    return sorted([*(p for lib in LIBRARIES for p in (PACKAGE / lib).rglob("*.py")), *shared])


@pytest.mark.parametrize("path", _library_modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_library_module_imports_no_ros_and_nothing_above_it(path):
    bad = {
        name
        for name in _imports(path)
        if any(name == f or name.startswith(f + ".") for f in FORBIDDEN)
    }
    assert not bad, f"{path.relative_to(PACKAGE)} imports {sorted(bad)}"


def test_mission_library_does_not_depend_on_the_planner():
    """The bridge flies PLAN.json from any source: mission/ uses only planning's error codes."""
    for path in sorted((PACKAGE / "mission").rglob("*.py")):
        uses = {n for n in _imports(path) if n.startswith("prfi_ros.planning")}
        assert uses <= {"prfi_ros.planning.errors"}, f"{path.name} imports {sorted(uses)}"


def test_shared_modules_import_nothing_of_prfi_ros_but_the_error_codes():
    """planning/ and mission/ both import them: they may not pull either layer in."""
    for name in SHARED_MODULES:
        uses = {n for n in _imports(PACKAGE / name) if n.startswith("prfi_ros")}
        assert uses <= {"prfi_ros.planning.errors"}, f"{name} imports {sorted(uses)}"


def test_the_checks_see_every_library():
    assert len(_library_modules()) > 40
