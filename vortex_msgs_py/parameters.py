"""Declared node parameters: one :class:`Param` row per parameter (type from its default,
description, range, length), checked the same way at start-up and by vortex-sil before a run;
and the check of the params files a node is started with (:func:`check_params_files`)."""
from __future__ import annotations

import array
import functools
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from vortex_common.config import section_applies


class ParameterError(ValueError):
    """A parameter value was refused; the message names the parameter and the reason."""


@dataclass(frozen=True)
class Param:
    """A declared parameter.

    default : float, int, bool, str or list of float (its type is the parameter's type);
    low/high : inclusive bounds, for numbers and for every element of a float list;
    length : required length of a list (None: any); choices : the values a string may take
    (None: any); tunable : whether it may be set on a running node (``ros2 param set``: the node
    validates the new set through its core and applies it between two control steps); the
    others (structural: files, topics, rates) are read-only.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    length: int | None = None
    choices: tuple[str, ...] | None = None
    tunable: bool = False

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(description=self.description + (" (tunable at run time)"
                                                                if self.tunable else ""),
                                read_only=not self.tunable)
        rng = ""
        if self.low is not None or self.high is not None:
            lo = -math.inf if self.low is None else self.low
            hi = math.inf if self.high is None else self.high
            rng = f" [{lo:g} .. {hi:g}]"
            if isinstance(self.default, float):
                d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                             to_value=float(hi))]
            elif isinstance(self.default, int) and not isinstance(self.default, bool):
                d.integer_range = [IntegerRange(from_value=int(max(lo, -2**63)),
                                                to_value=int(min(hi, 2**63 - 1)))]
        if isinstance(self.default, list):
            d.additional_constraints = (f"{self.length or 'any number of'} elements" + rng)
        if self.choices:
            d.additional_constraints = f"one of: {', '.join(self.choices)}"
        return d

    def check(self, value: Any, strict: bool = False) -> Any:
        """``value`` if it satisfies this row, else ParameterError with the reason.

        ``strict``: the value's own type must be the parameter's, as rclpy requires of a value
        from a params file (``1`` for a float parameter is refused: write ``1.0``). An
        ``array.array`` (what rclpy hands over for an array set through the parameter service:
        ``ros2 param set``) is taken as the list it holds.
        """
        if isinstance(value, array.array):
            value = value.tolist()
        if strict:
            self._check_type(value)
        items = value if isinstance(value, (list, tuple)) else [value]
        if isinstance(self.default, list):
            if not isinstance(value, (list, tuple)):
                raise ParameterError(f"{self.name}: expected a list of numbers, got {value!r}")
            if self.length is not None and len(value) != self.length:
                raise ParameterError(f"{self.name}: expected {self.length} elements, "
                                     f"got {len(value)}")
        if isinstance(self.default, (float, list)) or (isinstance(self.default, int)
                                                       and not isinstance(self.default, bool)):
            for v in items:
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ParameterError(f"{self.name}: expected a number, got {v!r}")
                if not math.isfinite(v):
                    raise ParameterError(f"{self.name}: must be finite, got {v!r}")
                if self.low is not None and v < self.low:
                    raise ParameterError(f"{self.name}: {v!r} is below the minimum {self.low:g}")
                if self.high is not None and v > self.high:
                    raise ParameterError(f"{self.name}: {v!r} is above the maximum {self.high:g}")
        if self.choices is not None and value not in self.choices:
            raise ParameterError(f"{self.name}: {value!r} is not one of {', '.join(self.choices)}")
        return list(value) if isinstance(self.default, list) else value

    def _check_type(self, value: Any) -> None:
        d = self.default
        if isinstance(d, list):
            if not isinstance(value, (list, tuple)):
                raise ParameterError(f"{self.name}: expected a list of floats, got {value!r}")
            bad = [v for v in value if not isinstance(v, float)]
            if bad:
                raise ParameterError(f"{self.name}: expected a list of floats (write 1.0, not 1), "
                                     f"got {bad[0]!r} in {list(value)!r}")
            return
        want = bool if isinstance(d, bool) else type(d)
        if type(value) is not want:
            hint = " (write 1.0, not 1)" if want is float and type(value) is int else ""
            raise ParameterError(f"{self.name}: expected a {want.__name__}{hint}, got "
                                 f"{type(value).__name__} {value!r}")


#: Parameters every rclpy node declares itself (name -> type), accepted in params files.
RCLPY_PARAMETERS = {"use_sim_time": bool, "start_type_description_service": bool}


def params_files(argv: Sequence[str]) -> list[str]:
    """The ``--params-file FILE`` arguments of the ROS arguments in ``argv`` (every
    ``--ros-args ... [--]`` section), in order."""
    out, in_ros, i = [], False, 0
    args = list(argv)
    while i < len(args):
        a = args[i]
        if a == "--ros-args":
            in_ros = True
        elif a == "--" and in_ros:
            in_ros = False
        elif in_ros and a == "--params-file" and i + 1 < len(args):
            out.append(args[i + 1])
            i += 1
        i += 1
    return out


def command_line_parameters(argv: Sequence[str]) -> list[tuple[str | None, str, str]]:
    """The ``-p [node:]name:=value`` (``--param``) rules of the ROS arguments in ``argv``
    (every ``--ros-args ... [--]`` section), in order: (node or None, name, value text)."""
    out: list[tuple[str | None, str, str]] = []
    in_ros, i = False, 0
    args = list(argv)
    while i < len(args):
        a = args[i]
        if a == "--ros-args":
            in_ros = True
        elif a == "--" and in_ros:
            in_ros = False
        elif in_ros and a in ("-p", "--param") and i + 1 < len(args):
            lhs, sep, text = args[i + 1].partition(":=")
            if sep:
                node, _, name = lhs.rpartition(":")
                out.append((node or None, name, text))
            i += 1
        i += 1
    return out


def command_line_overrides(argv: Sequence[str], node_name: str,
                           params: Sequence[Param]) -> dict[str, Any]:
    """The values the ``-p`` rules of ``argv`` give the node ``node_name`` (rules without a
    node, or for this one), checked like a params file's (the parameter's own type, its range;
    an unknown name is refused): name -> value, the last rule of a name winning.

    rclpy files a ``-p`` under the ``/**`` section of the parameters it read, and applies a
    file's section for the node (``/**/controller``) after it, so on its own a command-line
    value loses to any params file of the stack that sets the parameter (``-p kappa:=0.9``
    after nodes.yaml and tuning.yaml would run with 0.5). The node hands these values
    to rclpy as its overrides, which it applies last. ParameterError naming the rule."""
    table = {p.name: p for p in params}
    out: dict[str, Any] = {}
    for node, name, text in command_line_parameters(argv):
        if node is not None and node.lstrip("/") != node_name:
            continue
        where = f"-p {'' if node is None else node + ':'}{name}:={text}"
        try:                                 # rcl reads the value as YAML too
            value = yaml.safe_load(text) if text.strip() else None
        except yaml.YAMLError:
            value = None
        try:
            check_params_file_syntax(where, {"/**": {"ros__parameters": {name: value}}})
        except ParameterError:
            raise ParameterError(f"{where}: expected a bool, number, string or list of one "
                                 "of these") from None
        try:
            if name.startswith(QOS_OVERRIDES_PREFIX):
                check_qos_override(name, value)
            elif name in table:
                value = table[name].check(value, strict=True)
        except ParameterError as exc:
            raise ParameterError(f"{where}: {exc}") from None
        if not (name.startswith(QOS_OVERRIDES_PREFIX) or name in table
                or name in RCLPY_PARAMETERS):
            known = ", ".join(sorted(table)) or "none"
            raise ParameterError(f"{where}: unknown parameter '{name}' (this node has: "
                                 f"{known})")
        out[name] = value
    return out


_name_matches = section_applies


def _flatten(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested parameter mappings as rcl reads them: ``a: {b: 1}`` is parameter ``a.b``."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


_SCALARS = (bool, int, float, str)


def check_params_file_syntax(path: str, data: Mapping[str, Any]) -> None:
    """What rcl's params-file parser requires, checked before it sees the file (it logs its
    complaint and fails rclpy.init with a message that does not say which key): every section
    ``{ros__parameters: {...}}``, every value a bool, an integer, a float, a string or a list
    of one of these (all of one type). ParameterError naming the file, section and key."""
    for key, section in data.items():
        where = f"{path}: {key}"
        if not isinstance(section, Mapping) or set(section) != {"ros__parameters"} \
                or not isinstance(section["ros__parameters"], Mapping):
            raise ParameterError(f"{where}: expected exactly one key, 'ros__parameters', "
                                 "holding a mapping of parameters")
        for name, value in _flatten(section["ros__parameters"]).items():
            if isinstance(value, list):
                kinds = {type(v) for v in value}
                if not kinds <= set(_SCALARS) or len(kinds) > 1:
                    raise ParameterError(f"{where}: {name}: a list must hold values of one "
                                         f"type (bool, integer, float or string), got {value!r}")
            elif not isinstance(value, _SCALARS):
                raise ParameterError(f"{where}: {name}: expected a bool, number, string or "
                                     f"list, got {value!r}")
            if name in RCLPY_PARAMETERS and type(value) is not RCLPY_PARAMETERS[name]:
                # every rclpy node declares these while it is built, before any check of ours
                raise ParameterError(f"{where}: {name}: expected a "
                                     f"{RCLPY_PARAMETERS[name].__name__}, got {value!r}")


#: The QoS policies a params file may override per topic (node.QOS_OVERRIDE_POLICIES) and their
#: values: ``qos_overrides.<full topic name>.<publisher|subscription>[_<id>].<policy>``.
QOS_OVERRIDE_VALUES: dict[str, tuple[str, ...] | None] = {
    "history": ("keep_last", "keep_all", "system_default"),
    "depth": None,                                            # an integer >= 0
    "reliability": ("reliable", "best_effort", "system_default"),
    "durability": ("volatile", "transient_local", "system_default"),
}
QOS_OVERRIDES_PREFIX = "qos_overrides."


def check_qos_override(name: str, value: Any) -> None:
    """A ``qos_overrides.*`` entry of a params file: its form and value (rclpy would raise
    inside the node's constructor on a bad one, or ignore a misspelled policy). ParameterError
    with the reason."""
    topic, _, rest = name[len(QOS_OVERRIDES_PREFIX):].rpartition(".")
    topic, _, entity = topic.rpartition(".")
    policy = rest
    if not topic.startswith("/") or not (entity.startswith("publisher")
                                         or entity.startswith("subscription")):
        raise ParameterError(f"{name}: expected qos_overrides.<full topic name, e.g. "
                             "/manta/odometry>.<publisher|subscription>.<policy>")
    if policy not in QOS_OVERRIDE_VALUES:
        raise ParameterError(f"{name}: unknown QoS policy '{policy}' (one of: "
                             f"{', '.join(QOS_OVERRIDE_VALUES)})")
    choices = QOS_OVERRIDE_VALUES[policy]
    if choices is None:
        if type(value) is not int or value < 0:
            raise ParameterError(f"{name}: expected an integer >= 0, got {value!r}")
    elif value not in choices:
        raise ParameterError(f"{name}: {value!r} is not one of {', '.join(choices)}")


@functools.lru_cache(maxsize=1)
def graph_parameters() -> dict[str, tuple[tuple[str, Param], ...]]:
    """Every parameter a node of the graph (vortex_msgs_py.graph.NODES) declares: name ->
    ((node, row), ...). Imports every node's module (a fraction of a second), so it is asked only
    for a name of a shared section the starting node does not declare itself."""
    from .graph import NODES
    out: dict[str, list[tuple[str, Param]]] = {}
    for spec in NODES:
        for row in getattr(spec.node_class(), "PARAMS", ()):
            out.setdefault(row.name, []).append((spec.name, row))
    return {k: tuple(v) for k, v in out.items()}


def check_params_files(files: Sequence[tuple[str, Mapping[str, Any]]], fqn: str,
                       params: Sequence[Param],
                       others: Mapping[str, Sequence[tuple[str, Param]]] | None = None) -> None:
    """Check every section of the params files ``files`` ((path, parsed YAML) pairs) that applies
    to the node ``fqn``: each name must be one of ``params`` (or rclpy's own, e.g.
    use_sim_time) and each value of the parameter's own type and in its range. ParameterError
    naming the file, the section and the parameter otherwise.

    rclpy refuses such a value only in some cases: stacked after another file that sets the
    same parameter, a string for a float is silently dropped, and an unknown name (a typo)
    always is; the node would then run on its defaults.

    A section for several nodes (``/**``, ``/**/*``) holds other nodes' parameters too (the
    allocation settings the controller and the allocator share): a name this node does not
    declare must be one that another node of the graph declares (``others``, name -> ((node,
    row), ...); default :func:`graph_parameters`), with a value that node takes.
    """
    table = {p.name: p for p in params}
    for path, data in files:
        for key, section in data.items():
            if not _name_matches(key, fqn):
                continue
            where = f"{path}: {key}"
            check_params_file_syntax(path, {key: section})
            # A section for several nodes (`/**`, `/**/*`): a name this node does not declare
            # must be another node's (rclpy leaves it to them, and would drop a typo silently);
            # a section for this node alone (`/**/guidance`) must hold only its own.
            shared = str(key).rstrip("/").rsplit("/", 1)[-1] in ("*", "**")
            for name, value in _flatten(section["ros__parameters"]).items():
                if name.startswith(QOS_OVERRIDES_PREFIX):
                    try:
                        check_qos_override(name, value)
                    except ParameterError as exc:
                        raise ParameterError(f"{where}: {exc}") from None
                elif name in table:
                    try:
                        table[name].check(value, strict=True)
                    except ParameterError as exc:
                        raise ParameterError(f"{where}: {exc}") from None
                elif name in RCLPY_PARAMETERS:
                    pass
                elif not shared:
                    known = ", ".join(sorted(table)) or "none"
                    raise ParameterError(f"{where}: unknown parameter '{name}' (this node has: "
                                         f"{known})")
                else:
                    if others is None:
                        others = graph_parameters()
                    if name not in others:
                        raise ParameterError(
                            f"{where}: unknown parameter '{name}' (no node of the graph "
                            "declares it; a section for several nodes holds only their "
                            "parameters)")
                    for node, row in others[name]:
                        try:
                            row.check(value, strict=True)
                        except ParameterError as exc:
                            raise ParameterError(f"{where}: {exc} (a parameter of the "
                                                 f"{node})") from None
