"""One parameter mechanism for every node: a frozen dataclass, validated, declared on rclpy.

A node's parameters are ONE frozen dataclass whose fields are made with `param(...)`: a
default, a description, a unit, bounds, choices and whether a change at run time takes
effect (`live`). From it:

- `from_values(cls, values)` (plain Python, no ROS) checks every value and raises one
  `ParameterError` naming each bad parameter: wrong type, not finite, out of range, not one
  of the choices, and the dataclass's own cross-field checks (an optional
  `validate(self) -> dict[str, str]` method). An integer is accepted for a float.
- `declare_params(node, cls, argv)` declares every field with a ParameterDescriptor (the
  description with its unit, the range, `read_only` for what is read at startup only), from
  the values the user gave, and keeps the live ones settable: a set is checked by the same
  rules and, when valid, hands a new frozen instance to the node.

Why the command line is read here too: rcl merges `--params-file` and `-p` overrides into
one value per parameter with one slot per type (bool, integer, double, string, ...); a
`-p` override only replaces the slot of its own type, and rclpy reads the slots in that
fixed order. So with `--params-file config/x.yaml -p lift_height_m:=abc` the file's double
shadows the user's string and the typo is silently replaced by the file's value. The `-p`
rules are therefore parsed from the command line as well, and where the last one differs in
type from what rclpy reports, the user's value is the one validated.

rclpy is never imported here: planning and network modules import their dataclasses and
must stay free of it (pyproject's import contracts); the ROS message types are imported
where a node declares its parameters.
"""

from __future__ import annotations

import math
import sys
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import MISSING, Field, dataclass, field, fields
from pathlib import Path
from typing import Any, TypeVar

import yaml

P = TypeVar("P")
KINDS = (bool, int, float, str)
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
LIVE_NOTE = "Live: a set takes effect from the node's next cycle or run."
STARTUP_NOTE = "Read-only: read once at startup (restart the node to change it)."


@dataclass(frozen=True)
class ParamSpec:
    """What `param()` stores in a field's metadata."""

    description: str
    unit: str | None = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False          # True: value must be > low (else >= low)
    high_open: bool = False         # True: value must be < high (else <= high)
    choices: tuple[str, ...] | None = None
    live: bool = False

    def text(self) -> str:
        unit = f" [{self.unit}]" if self.unit else ""
        return f"{self.description}{unit}. {LIVE_NOTE if self.live else STARTUP_NOTE}"

    def constraints(self) -> str:
        """The bounds and choices in words (ros2 param describe's 'additional constraints')."""
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {self.low}")
        if self.high is not None:
            parts.append(f"{'<' if self.high_open else '<='} {self.high}")
        if self.choices:
            parts.append("one of " + ", ".join(self.choices))
        return " and ".join(parts)


def param(default: Any, description: str, *, unit: str | None = None,
          low: float | None = None, high: float | None = None, low_open: bool = False,
          high_open: bool = False, choices: Iterable[str] | None = None,
          live: bool = False) -> Any:
    """A dataclass field for one parameter (see ParamSpec)."""
    spec = ParamSpec(description, unit, low, high, low_open, high_open,
                     tuple(choices) if choices is not None else None, live)
    return field(default=default, metadata={"param": spec})


class ParameterError(ValueError):
    """One or more parameters are invalid; `problems` maps each name to what is wrong."""

    def __init__(self, problems: Mapping[str, str]):
        self.problems = dict(problems)
        super().__init__("invalid parameters: " + "; ".join(
            f"{name}: {why}" for name, why in self.problems.items()))


# ------------------------------------------------------------------------- the dataclass

def spec_of(f: Field) -> ParamSpec:
    spec = f.metadata.get("param")
    if spec is None:
        raise TypeError(f"field '{f.name}' was not made with ros_common.params.param()")
    return spec


def kinds_of(cls: type) -> dict[str, type]:
    """Field name -> bool, int, float or str (the annotations, resolved)."""
    hints = typing.get_type_hints(cls)
    kinds = {f.name: hints[f.name] for f in fields(cls)}
    bad = {n: k for n, k in kinds.items() if k not in KINDS}
    if bad:
        raise TypeError(f"{cls.__name__}: parameters must be bool, int, float or str: {bad}")
    return kinds


def defaults(cls: type) -> dict[str, Any]:
    return {f.name: f.default for f in fields(cls) if f.default is not MISSING}


def live_names(cls: type) -> frozenset[str]:
    return frozenset(f.name for f in fields(cls) if spec_of(f).live)


def values_of(params: Any) -> dict[str, Any]:
    return {f.name: getattr(params, f.name) for f in fields(params)}


# ------------------------------------------------------------------------- validation

def _typed(kind: type, value: Any) -> tuple[Any, str | None]:
    """The value as `kind` (an int is taken for a float), or why it cannot be."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is bool:
        return (value, None) if isinstance(value, bool) else (None, f"must be true or false, got {value!r}")
    if kind is int:
        return (value, None) if number and isinstance(value, int) else \
            (None, f"must be an integer, got {value!r}")
    if kind is float:
        if not number:
            return None, f"must be a number, got {value!r}"
        if not math.isfinite(value):
            return None, f"must be finite, got {value!r}"
        return float(value), None
    return (value, None) if isinstance(value, str) else (None, f"must be a string, got {value!r}")


def _bounds_problem(spec: ParamSpec, value: Any) -> str | None:
    if spec.low is not None and (value <= spec.low if spec.low_open else value < spec.low):
        return f"must be {'>' if spec.low_open else '>='} {spec.low}, got {value}"
    if spec.high is not None and (value >= spec.high if spec.high_open else value > spec.high):
        return f"must be {'<' if spec.high_open else '<='} {spec.high}, got {value}"
    if spec.choices is not None and value not in spec.choices:
        return f"must be one of {', '.join(spec.choices)}, got {value!r}"
    return None


def check_value(f: Field, kind: type, value: Any) -> tuple[Any, str | None]:
    """One field's value, typed, or why it is invalid (type, finiteness, bounds, choices)."""
    typed, why = _typed(kind, value)
    if why is None:
        why = _bounds_problem(spec_of(f), typed)
    return typed, why


def from_values(cls: type[P], values: Mapping[str, Any]) -> P:
    """An instance of the parameter dataclass from name -> value (missing names take their
    defaults, names the class does not have are ignored).

    Raises ParameterError naming every invalid parameter. The cross-field checks
    (`validate()`) run on the valid values, a field that failed its own check keeping its
    default there; a field keeps its own first problem.
    """
    kinds = kinds_of(cls)
    merged = {**defaults(cls), **{k: v for k, v in values.items() if k in kinds}}
    problems: dict[str, str] = {}
    typed: dict[str, Any] = {}
    for f in fields(cls):
        value, why = check_value(f, kinds[f.name], merged[f.name])
        if why is None:
            typed[f.name] = value
        else:
            problems[f.name], typed[f.name] = why, f.default
    params = cls(**typed)
    check = getattr(params, "validate", None)
    for name, why in (check() if check is not None else {}).items():
        problems.setdefault(name, why)
    if problems:
        raise ParameterError(problems)
    return params


def load_yaml_params(cls: type[P], path: str | Path) -> P:
    """The `/**: ros__parameters` block of a ROS parameter file, validated."""
    with open(path) as f:
        raw = yaml.safe_load(f) or {}
    return from_values(cls, (raw.get("/**") or {}).get("ros__parameters") or {})


# ------------------------------------------------------------------------- the command line

_TRUE = {"y", "Y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"}
_FALSE = {"n", "N", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"}
# rcl arguments that take an operand (skipped, so an operand is never read as a flag)
_WITH_OPERAND = {"-r", "--remap", "-e", "--enclave", "--log-level", "--log-config-file",
                 "--log-file-name"}


def parse_rule_value(text: str) -> Any:
    """The value of a `-p name:=value` rule as rcl's YAML parser types it: bool words, then
    integer, then float, else a string; quotes force a string, [..] is a list."""
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    if text.startswith("["):
        try:
            return yaml.safe_load(text)
        except yaml.YAMLError:
            return text
    if text in _TRUE or text in _FALSE:
        return text in _TRUE
    if text.lstrip("+-").lower() in (".nan", ".inf"):        # YAML's spellings
        return float(text.replace(".", "", 1))
    for convert in (lambda s: int(s, 0), float):
        try:
            return convert(text)
        except ValueError:
            pass
    return text


def _ros_args(argv: Sequence[str]) -> list[tuple[str, str]]:
    """(flag, operand) of the `-p`/`--param` and `--params-file` arguments inside
    `--ros-args ... [--]` sections, in order."""
    out, inside, i = [], False, 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--ros-args":
            inside = True
        elif inside and arg == "--":
            inside = False
        elif inside and i + 1 < len(argv) and arg in ("-p", "--param", "--params-file"):
            out.append(("-p" if arg != "--params-file" else "--params-file", argv[i + 1]))
            i += 1
        elif inside and arg in _WITH_OPERAND:
            i += 1
        i += 1
    return out


def _file_names(path: str) -> set[str]:
    """Every parameter name a parameter file sets, for any node (a file it cannot read: none;
    rclpy.init would have refused it already)."""
    try:
        with open(path) as f:
            raw = yaml.safe_load(f)
    except (OSError, yaml.YAMLError):
        return set()
    names: set[str] = set()

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                if key == "ros__parameters" and isinstance(value, dict):
                    names.update(_flat_names(value))
                else:
                    walk(value)

    walk(raw)
    return names


def _flat_names(block: dict, prefix: str = "") -> set[str]:
    names: set[str] = set()
    for key, value in block.items():
        name = f"{prefix}{key}"
        names |= _flat_names(value, name + ".") if isinstance(value, dict) else {name}
    return names


def _rule_target(rule: str, node_names: Iterable[str]) -> tuple[str, str] | None:
    """(parameter, value text) of a `[node:]name:=value` rule meant for this node."""
    key, sep, text = rule.partition(":=")
    if not sep:
        return None
    node, colon, name = key.rpartition(":")
    if colon and node not in {*node_names, "*", "**", "/**"}:
        return None
    return name, text


def command_line_overrides(argv: Sequence[str], node_name: str,
                           fully_qualified_name: str) -> dict[str, Any]:
    """Parameter values of the `-p` rules for this node that no later `--params-file`
    sets again (rcl applies the arguments in order, the last one winning)."""
    names = {node_name, fully_qualified_name, fully_qualified_name.lstrip("/")}
    values: dict[str, Any] = {}
    for flag, operand in _ros_args(argv):
        if flag == "--params-file":
            for name in _file_names(operand):
                values.pop(name, None)
            continue
        target = _rule_target(operand, names)
        if target is not None:
            values[target[0]] = parse_rule_value(target[1])
    return values


def user_values(rcl_overrides: Mapping[str, Any], command_line: Mapping[str, Any]) -> dict[str, Any]:
    """The values the user gave: rcl's merged overrides, replaced by the last `-p` rule
    where that rule's type differs (rcl kept the other type's value; see the module doc)."""
    values = dict(rcl_overrides)
    for name, value in command_line.items():
        if name not in values or type(values[name]) is not type(value):
            values[name] = value
    return values


# ------------------------------------------------------------------------- rclpy

def descriptor(f: Field, kind: type) -> Any:
    """The ParameterDescriptor of one field: description with unit and whether it is live,
    the range (so `ros2 param describe` shows it), read_only unless live."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    spec = spec_of(f)
    d = ParameterDescriptor(description=spec.text(), additional_constraints=spec.constraints(),
                            read_only=not spec.live)
    bounded = spec.low is not None or spec.high is not None
    if kind is float and bounded:
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low) if spec.low is not None else -math.inf,
            to_value=float(spec.high) if spec.high is not None else math.inf, step=0.0)]
    elif kind is int and bounded:
        d.integer_range = [IntegerRange(
            from_value=int(spec.low) if spec.low is not None else INT64_MIN,
            to_value=int(spec.high) if spec.high is not None else INT64_MAX, step=0)]
    return d


class LiveParams:
    """The node's current parameter instance and the rclpy set callbacks that replace it."""

    def __init__(self, cls: type, current: Any, on_change: Callable[[Any], None] | None):
        self.cls, self.current, self.on_change = cls, current, on_change
        kinds = kinds_of(cls)
        self.names = frozenset(kinds)
        self.floats = frozenset(n for n, k in kinds.items() if k is float)

    def coerce(self, parameters: list) -> list:
        """Pre-set: an integer set on a float parameter (`ros2 param set x 2`) becomes 2.0,
        as on the command line; the declared type is double."""
        return [type(p)(p.name, value=float(p.value))
                if p.name in self.floats and type(p.value) is int else p for p in parameters]

    def check(self, parameters: list) -> Any:
        """On-set (rclpy has refused read-only parameters and wrong types already): refuses
        an invalid value with the reason; otherwise the new instance goes to on_change
        before rclpy stores the values."""
        from rcl_interfaces.msg import SetParametersResult

        mine = {p.name: p.value for p in parameters if p.name in self.names}
        if not mine:
            return SetParametersResult(successful=True)
        try:
            new = from_values(self.cls, {**values_of(self.current), **mine})
        except ParameterError as e:
            return SetParametersResult(successful=False, reason=str(e))
        self.current = new
        if self.on_change is not None:
            self.on_change(new)
        return SetParametersResult(successful=True)


def _warn_unknown(node: Any, names: Iterable[str], known: frozenset[str]) -> None:
    for name in sorted(set(names) - known):
        if not node.has_parameter(name) and not name.startswith("qos_overrides."):
            node.get_logger().warning(f"parameter '{name}' (command line or parameter file) is "
                                      f"not a parameter of this node: ignored")


def declare_params(node: Any, cls: type[P], argv: Sequence[str] | None = None,
                   on_change: Callable[[P], None] | None = None) -> P:
    """Declares every field of `cls` on an rclpy node and returns the validated instance.

    The values are the user's (parameter files and `-p` rules of `argv`, default
    sys.argv, as rclpy.init was given them), checked by `from_values`; ParameterError names
    each bad one (nothing is declared then). Afterwards a valid set of a live parameter
    calls on_change(new instance); any other set is refused with the reason.
    """
    # rclpy keeps the rcl-merged overrides of this node here and offers no public getter
    rcl = {name: p.value for name, p in node._parameter_overrides.items()}
    cli = command_line_overrides(argv if argv is not None else sys.argv, node.get_name(),
                                 node.get_fully_qualified_name())
    values = user_values(rcl, cli)
    kinds = kinds_of(cls)
    _warn_unknown(node, values, frozenset(kinds))
    params = from_values(cls, values)
    for f in fields(cls):
        node.declare_parameter(f.name, getattr(params, f.name), descriptor(f, kinds[f.name]),
                               ignore_override=True)
    live = LiveParams(cls, params, on_change)
    node.add_pre_set_parameters_callback(live.coerce)
    node.add_on_set_parameters_callback(live.check)
    return params
