"""Declare a node's parameters from one table of specs: descriptor, unit, range, and checks.

Each node lists its parameters once as `Param` specs; `declare_all` declares them with
`ParameterDescriptor`s (description with the unit, FloatingPointRange / IntegerRange), then
checks what ROS ranges cannot express (exclusive bounds, array lengths, choices) and raises
`ParameterError` naming the parameter and the reason. Defaults here must equal the documented
defaults in the package's config YAML; a test compares them.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from typing import Any, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterValueException


class ParameterError(ValueError):
    """A parameter value was refused; the message names the parameter and why."""


@dataclass(frozen=True)
class Param:
    name: str
    default: Any
    description: str
    unit: str = ""
    low: float | None = None          # inclusive unless low_exclusive
    high: float | None = None         # inclusive
    low_exclusive: bool = False
    choices: Sequence[str] = ()
    length: int | None = None         # exact length for array parameters
    min_length: int | None = None
    read_only: bool = True
    basis: str = ""                   # why the default holds (written above it in the YAML)

    def descriptor(self) -> ParameterDescriptor:
        text = self.description + (f" [{self.unit}]" if self.unit else "")
        if self.choices:
            text += f" (one of: {', '.join(self.choices)})"
        desc = ParameterDescriptor(name=self.name, description=text, read_only=self.read_only)
        if isinstance(self.default, (list, tuple)):
            # An empty list from the command line or a file has no element type (rclpy calls it
            # a byte array); element types are checked in check() instead.
            desc.dynamic_typing = True
        if not isinstance(self.default, (list, tuple)) and not isinstance(self.default, bool):
            if isinstance(self.default, int) and self.low is not None and self.high is not None:
                desc.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=0)]
            elif isinstance(self.default, float) and self.low is not None and self.high is not None:
                desc.floating_point_range = [FloatingPointRange(from_value=float(self.low),
                                                                to_value=float(self.high), step=0.0)]
        return desc

    def check(self, value) -> None:
        """Raise ParameterError if `value` breaks a constraint ROS itself does not check."""
        values = list(value) if isinstance(value, (list, tuple)) else [value]
        if isinstance(self.default, (list, tuple)) != isinstance(value, (list, tuple)):
            self._refuse(value, "must be a list" if isinstance(self.default, (list, tuple)) else "must not be a list")
        if isinstance(value, (list, tuple)) and self.default:
            want = str if isinstance(self.default[0], str) else (int, float)
            if not all(isinstance(v, want) and not isinstance(v, bool) for v in values):
                self._refuse(value, f"entries must be {'strings' if want is str else 'numbers'}")
        if isinstance(value, (list, tuple)):
            if self.length is not None and len(values) != self.length:
                self._refuse(value, f"needs exactly {self.length} entries")
            if self.min_length is not None and len(values) < self.min_length:
                self._refuse(value, f"needs at least {self.min_length} entries")
        if self.choices and value not in self.choices:
            self._refuse(value, f"must be one of {list(self.choices)}")
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                continue
            if not math.isfinite(v):
                self._refuse(value, "must be finite")
            if self.low is not None and (v <= self.low if self.low_exclusive else v < self.low):
                self._refuse(value, f"must be {'>' if self.low_exclusive else '>='} {self.low}")
            if self.high is not None and v > self.high:
                self._refuse(value, f"must be <= {self.high}")

    def _refuse(self, value, why):
        raise ParameterError(f"parameter '{self.name}' = {value!r} refused: {why} ({self.description})")


def declare_all(node, specs: Sequence[Param]) -> dict:
    """Declare every spec on `node`, check the values, and return {name: value}."""
    values = {}
    # Reported first: a bad value among the known names below stops the node, and its unknown
    # ones would go unseen.
    node.unknown_parameters = unknown_overrides(node, specs)
    for name in node.unknown_parameters:
        # A typo in a params file or a -p would otherwise leave the default in force unseen.
        node.get_logger().warning(f"parameter '{name}' is not one of this node's: ignored"
                                  f"{nearest(name, [spec.name for spec in specs])}")
    for spec in specs:
        try:
            param = node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except InvalidParameterValueException as exc:
            raise ParameterError(f"parameter '{spec.name}' refused: {exc} ({spec.description})") from exc
        except Exception as exc:  # wrong type from a params file, e.g. a string for a double
            raise ParameterError(f"parameter '{spec.name}' refused: {exc}") from exc
        value = param.value
        if isinstance(spec.default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
            value = list(value)
            if spec.default and isinstance(spec.default[0], float):
                value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
        spec.check(value)
        values[spec.name] = value
    return values


# Parameters every rclpy node may be given that no spec table lists.
_ROS_BUILTIN = ("use_sim_time", "start_type_description_service")


def is_ros_parameter(name: str) -> bool:
    """ROS's own parameters (use_sim_time, the QoS overrides, ...), which rclpy handles for
    every node and no node's table lists."""
    return name in _ROS_BUILTIN or name == "qos_overrides" or name.startswith("qos_overrides.")


def unknown_overrides(node, specs: Sequence[Param]) -> list:
    """Names given to `node` (its parameter overrides: --ros-args -p, a params file,
    parameter_overrides=) that `specs` does not declare, in order."""
    known = {spec.name for spec in specs}
    given = getattr(node, "_parameter_overrides", None) or {}
    return [name for name in given if name not in known and not is_ros_parameter(name)]


def _kind(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        return "a list"
    return type(value).__name__


def _exponent_number(value):
    """A number written like 1e-5 that YAML 1.1 (PyYAML) leaves a string, as the number; any other
    value unchanged."""
    if isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            return value
        if math.isfinite(number) and any(c.isdigit() for c in value):
            return number
    return value


def coerce(spec: Param, value, label: str | None = None):
    """`value` as the type of `spec`'s default (an integer for a double is converted, and so
    are integer entries of a list of doubles), checked against the spec; ParameterError naming
    the parameter (as `label`) and the reason otherwise."""
    label = label or spec.name
    default = spec.default
    if type(value).__module__ == "numpy" and getattr(value, "ndim", None) in (0, 1):
        value = value.tolist()      # a numpy scalar or vector: the Python number(s) it holds

    def refuse(why):
        raise ParameterError(f"parameter '{label}' = {value!r} refused: {why} ({spec.description})")

    if isinstance(default, bool):
        if not isinstance(value, bool):
            refuse(f"must be true or false, not {_kind(value)}")
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            refuse(f"must be an integer, not {_kind(value)}")
    elif isinstance(default, float):
        value = _exponent_number(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            refuse(f"must be a number, not {_kind(value)}")
        value = float(value)
    elif isinstance(default, str):
        if not isinstance(value, str):
            refuse(f"must be a string, not {_kind(value)}")
    elif isinstance(default, (list, tuple)):
        if not isinstance(value, (list, tuple)):
            refuse(f"must be a list, not {_kind(value)}")
        value = list(value)
        if default and isinstance(default[0], float):
            value = [_exponent_number(v) for v in value]
            value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    try:
        spec.check(value)
    except ParameterError as exc:
        raise ParameterError(str(exc).replace(f"parameter '{spec.name}'", f"parameter '{label}'", 1)) from None
    return value


def nearest(name: str, known, prefix: str = "") -> str:
    """' (did you mean PREFIX+X?)' for the closest known name X, or ''."""
    import difflib

    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f" (did you mean '{prefix}{close[0]}'?)" if close else ""


def check_values(specs: Sequence[Param], values: dict, prefix: str = "") -> dict:
    """{name: coerced value} of `values` checked against the table `specs`: unknown names are
    refused with the nearest known one, values with the reason. prefix: e.g. 'planner.'."""
    table = {spec.name: spec for spec in specs}
    out = {}
    for name, value in values.items():
        if name not in table and is_ros_parameter(name.split(".", 1)[0]):
            raise ParameterError(f"parameter '{prefix}{name}' is ROS's own, not one of this node's: the nodes foa "
                                 "starts take their time from the lockstep clock or the bag, their QoS from "
                                 "foa_common.qos")
        if name not in table:
            raise ParameterError(f"unknown parameter '{prefix}{name}'{nearest(name, table, prefix)}")
        out[name] = coerce(table[name], value, f"{prefix}{name}")
    return out


def table_text(specs: Sequence[Param]) -> str:
    """The parameter table of a node for --help: name, type, default, unit, range, meaning."""
    rows = [("parameter", "default", "unit", "range", "meaning")]
    for spec in specs:
        rows.append((spec.name, _yaml_value(spec.default), spec.unit, _range_text(spec), spec.description))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    return "\n".join("  " + "  ".join(r[i].ljust(widths[i]) for i in range(4)) + "  " + r[4] for r in rows)


def _yaml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, str) for v in value):
            return "[" + ", ".join(f'"{v}"' for v in value) + "]"
        return "[" + ", ".join(_yaml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _range_text(spec: Param) -> str:
    if spec.choices:
        return "one of " + ", ".join(spec.choices)
    if spec.low is None and spec.high is None:
        return ""
    lo = "" if spec.low is None else f"{'>' if spec.low_exclusive else '>='} {spec.low:.10g}"
    hi = "" if spec.high is None else f"<= {spec.high:.10g}"
    return ", ".join(x for x in (lo, hi) if x)


def to_yaml(node_name: str, specs: Sequence[Param], title: str) -> str:
    """A ROS 2 params file of the defaults, each documented: meaning, unit, range."""
    lines = [f"# {title}", "# Generated from the node's parameter table (scripts/gen_param_yaml.py); a test",
             "# checks that this file and the node's declared defaults agree.",
             "# Format per entry: value  # meaning [unit] (range)", f"{node_name}:", "  ros__parameters:"]
    for spec in specs:
        unit = f" [{spec.unit}]" if spec.unit else ""
        rng = _range_text(spec)
        if spec.basis:
            lines += [f"    # {line}" for line in textwrap.wrap(f"basis: {spec.basis}", 92)]
        lines.append(f"    {spec.name}: {_yaml_value(spec.default)}  # {spec.description}{unit}"
                     + (f" ({rng})" if rng else ""))
    return "\n".join(lines) + "\n"
