"""Declared node parameters with descriptors, ranges and checks that name the key.

Each node lists its parameters as :class:`ParamSpec` values. :func:`declare` declares them
with a ``ParameterDescriptor`` (description, range, read-only), turns a bad start-up
value into a :class:`~prfi_ros.planning.errors.ConfigError` naming the key, and takes an
integer for a float parameter as a float, at start-up and at run time alike;
:func:`parameter_validator` gives the ``add_on_set_parameters_callback`` callback that
rejects a bad run-time update with a reason. rclpy checks a declared type and a scalar
range itself; the specs add choices, element-wise ranges of arrays and cross-key checks.

>>> spec = ParamSpec("relays", 2, "number of relay UAVs", value_range=(1, 6))
>>> check_value(spec, 7)
'relays must be in [1, 6], got 7'
>>> check_value(ParamSpec("planner", "prfi", "planner", choices=("prfi", "prm")), "rrt")
"planner must be one of prfi, prm, got 'rrt'"
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from prfi_ros.planning.errors import ConfigError


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its default (which fixes the type), what it means, and its limits.

    ``value_range`` is inclusive and applies to numbers and to every element of a number
    array; ``choices`` restricts strings; ``length`` fixes an array's length; ``check``
    returns a reason when a value is bad (``None`` when good).
    """

    name: str
    default: Any
    description: str
    value_range: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None
    length: int | None = None
    read_only: bool = False
    check: Callable[[Any], str | None] | None = None


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of ``spec`` (range only for scalar numbers)."""
    text = spec.description
    if spec.choices:
        text += f" (one of: {', '.join(spec.choices)})"
    desc = ParameterDescriptor(description=text, read_only=spec.read_only)
    default = spec.default
    if spec.value_range is not None and not isinstance(default, bool):
        lo, hi = spec.value_range
        if isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        elif isinstance(default, float):
            desc.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
            ]
        else:
            desc.additional_constraints = f"every element in [{lo}, {hi}]"
    return desc


def _in_range(value: float, value_range: tuple[float, float]) -> bool:
    lo, hi = value_range
    return math.isfinite(value) and lo <= value <= hi


def check_value(spec: ParamSpec, value: Any) -> str | None:
    """Why ``value`` is bad for ``spec``, or ``None`` if it is good."""
    name = spec.name
    if spec.choices is not None and value not in spec.choices:
        return f"{name} must be one of {', '.join(spec.choices)}, got {value!r}"
    is_array = not isinstance(value, str | int | float)
    shown = list(value) if is_array else value
    if spec.value_range is not None and not isinstance(value, str):
        lo, hi = spec.value_range
        items = list(value) if is_array else [value]
        bad = [
            v
            for v in items
            if isinstance(v, bool) or not isinstance(v, int | float) or not _in_range(v, (lo, hi))
        ]
        if bad:
            every = " (every element)" if is_array else ""
            return f"{name} must be in [{lo:g}, {hi:g}]{every}, got {shown!r}"
    if spec.length is not None and is_array and len(shown) != spec.length:
        return f"{name} must have {spec.length} elements, got {shown!r}"
    if spec.check is not None:
        return spec.check(value)
    return None


def as_declared_type(spec: ParamSpec, value: Any) -> Any:
    """An integer (or integer list) given for a float (or float list) parameter, as floats
    (``3`` for ``3.0``, as a YAML file or ``ros2 param set`` writes it); ``None`` otherwise."""

    def is_int(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    if isinstance(spec.default, float) and is_int(value):
        return float(value)
    if (
        isinstance(spec.default, list)
        and spec.default
        and isinstance(spec.default[0], float)
        and isinstance(value, Sequence)  # a list, or the array.array a service gives
        and not isinstance(value, str)
        and len(value) > 0
        and all(is_int(v) for v in value)
    ):
        return [float(v) for v in value]
    return None


def _coerced_override(node: Node, spec: ParamSpec) -> Any:
    """An integer start-up override of a float parameter, as a float (``3`` for ``3.0``)."""
    overrides = getattr(node, "_parameter_overrides", {})
    if spec.name in overrides:
        return as_declared_type(spec, overrides[spec.name].value)
    return None


def integers_as_floats(
    specs: Sequence[ParamSpec],
) -> Callable[[list[Parameter]], list[Parameter]]:
    """A pre-set-parameters callback: run-time updates with an integer for a float parameter
    (``ros2 param set /planner_node max_speed_mps 3``) become floats, as at start-up; rclpy
    refused them ("Wrong parameter type")."""
    by_name = {s.name: s for s in specs}

    def coerce(params: list[Parameter]) -> list[Parameter]:
        out = []
        for p in params:
            spec = by_name.get(p.name)
            value = as_declared_type(spec, p.value) if spec is not None else None
            out.append(p if value is None else Parameter(p.name, value=value))
        return out

    return coerce


def declare(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare every spec on ``node``; return the values. ConfigError names a bad key."""
    values: dict[str, Any] = {}
    for spec in specs:
        desc = descriptor(spec)
        try:
            param = node.declare_parameter(spec.name, spec.default, desc)
        except InvalidParameterTypeException as exc:
            coerced = _coerced_override(node, spec)
            if coerced is None:
                raise ConfigError(spec.name, f"wrong type: {exc}") from exc
            try:
                param = node.declare_parameter(spec.name, coerced, desc, ignore_override=True)
            except ParameterException as exc2:
                raise ConfigError(spec.name, str(exc2)) from exc2
        except InvalidParameterValueException as exc:
            raise ConfigError(spec.name, str(exc)) from exc
        if param.value is None:  # e.g. ``-p name:=[]``: ROS 2 cannot type an empty list
            raise ConfigError(
                spec.name,
                f"has no value (an empty list [] has no type in ROS 2); expected a value "
                f"like {spec.default!r}",
            )
        values[spec.name] = param.value
    for spec in specs:
        reason = check_value(spec, values[spec.name])
        if reason:
            raise ConfigError(spec.name, reason)
    node.add_pre_set_parameters_callback(integers_as_floats(specs))
    return values


def parameter_validator(
    specs: Sequence[ParamSpec],
    current: Callable[[], Mapping[str, Any]],
    cross_check: Callable[[Mapping[str, Any]], str | None] | None = None,
) -> Callable[[list[Parameter]], SetParametersResult]:
    """An on-set-parameters callback: per-key checks, then ``cross_check`` on the new set.

    ``current`` returns the node's present values; the cross check sees them updated with
    the proposed ones and returns a reason to reject, or ``None``.
    """
    by_name = {s.name: s for s in specs}

    def validate(params: list[Parameter]) -> SetParametersResult:
        try:
            reason = _reason(params)
        except Exception as exc:  # an exception here would end the node: reject instead
            names = ", ".join(p.name for p in params)
            reason = f"{names}: the update could not be checked: {exc!r}"
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _reason(params: list[Parameter]) -> str | None:
        proposed = dict(current())
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue
            reason = check_value(spec, p.value)
            if reason:
                return reason
            proposed[p.name] = p.value
        return cross_check(proposed) if cross_check is not None else None

    return validate


def current_values(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """The present values of the spec'd parameters of ``node``."""
    return {s.name: node.get_parameter(s.name).value for s in specs}
