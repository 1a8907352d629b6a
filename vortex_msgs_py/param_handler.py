"""A node's parameters and their live tuning, in the shape of nav2's ``ParameterHandler``
(``nav2_regulated_pure_pursuit_controller/parameter_handler.cpp``): the rows are declared with
their descriptors, a new set is validated in the on-set-parameters callback (a refusal names the
reason and changes nothing) and applied in the post-set callback, which rclpy calls only once
every on-set callback has accepted the set and the values are stored."""
from __future__ import annotations

from typing import Any, Callable, Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from .parameters import Param, ParameterError, check_params_files, command_line_overrides

#: ``validate(values, changed) -> staged``: build what the new set needs (the core objects:
#: their constructors validate) without touching the running ones; raise a ValueError to refuse.
Validate = Callable[[dict[str, Any], dict[str, Any]], Any]
#: ``apply(values, changed, staged)``: swap in what ``validate`` built; must not fail.
Apply = Callable[[dict[str, Any], dict[str, Any], Any], None]


def with_command_line(kwargs: dict[str, Any], name: str, params: Sequence[Param],
                      command_line: Sequence[str]) -> dict[str, Any]:
    """The ``rclpy.node.Node`` keyword arguments ``kwargs`` of node ``name`` with the
    ``-p name:=value`` rules of its command line (``command_line``: the process's arguments,
    run_node passes them; and ``cli_args``) as parameter overrides. They win over every params
    file, as users of a ROS 2 node expect; rclpy would apply a file's section for this node
    after them (parameters.command_line_overrides)."""
    cli = command_line_overrides(list(command_line) + list(kwargs.get("cli_args") or []),
                                 name, params)
    if not cli:
        return kwargs
    kwargs = dict(kwargs)
    given = list(kwargs.pop("parameter_overrides", None) or [])
    kwargs["parameter_overrides"] = [Parameter(k, value=v) for k, v in cli.items()] + given
    return kwargs


class ParameterHandler:
    """The parameters ``params`` of ``node``: ``params_files`` (path, parsed) checked against
    them, declared with their descriptions and ranges, the values checked by :meth:`Param.check`
    and kept in :attr:`values`.

    The tunable ones (``Param.tunable``) may be set on the running node. The on-set callback
    checks the whole new set (types, ranges; a structural parameter is read-only) and hands it
    to ``validate``; the post-set callback hands what that built to ``apply`` and stores the
    values. rclpy calls the post-set callbacks only when every on-set callback of the node
    accepted the set, so a refused value, by this handler or another, changes nothing. The
    executor runs one callback at a time: the change lands between two control steps.
    """

    def __init__(self, node: Node, params: Sequence[Param], validate: Validate,
                 apply: Apply, params_files: Sequence[tuple[str, Any]] = ()) -> None:
        # The params files the node was started with (run_node passes them), checked before
        # the rows are declared (rclpy applies them then): a wrong name or type in any file of
        # a stack is refused by name.
        check_params_files(params_files, node.get_fully_qualified_name(), params)
        self.node = node
        self.rows = {prm.name: prm for prm in params}
        self.values: dict[str, Any] = {}
        for prm in params:
            try:
                value = node.declare_parameter(prm.name, prm.default, prm.descriptor()).value
            except ParameterException as exc:
                raise ParameterError(f"{prm.name}: {exc}") from None
            self.values[prm.name] = prm.check(value)
        self.retunes = 0
        self._validate, self._apply = validate, apply
        #: (changed values, what validate built) of the set the on-set callback accepted last
        self._pending: tuple[dict[str, Any], Any] | None = None
        node.add_on_set_parameters_callback(self.validate_parameter_updates)
        node.add_post_set_parameters_callback(self.update_parameters)

    def validate_parameter_updates(self, changes: list[Parameter]) -> SetParametersResult:
        """The on-set callback: accept or refuse the set ``changes``, with the reason."""
        self._pending = None
        new: dict[str, Any] = {}
        for prm in changes:
            row = self.rows.get(prm.name)
            if row is None:
                continue          # rclpy's own (use_sim_time) and the QoS overrides: rclpy's say
            if not row.tunable:
                return SetParametersResult(successful=False, reason=(
                    f"{prm.name}: read-only (structural; restart the node to change it)"))
            try:
                new[prm.name] = row.check(prm.value, strict=True)
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if not new:
            return SetParametersResult(successful=True)
        try:
            staged = self._validate({**self.values, **new}, new)
        except ValueError as exc:            # the core refused the set (its message says why)
            return SetParametersResult(successful=False, reason=f"refused: {exc}")
        self._pending = (new, staged)
        return SetParametersResult(successful=True)

    def update_parameters(self, changes: list[Parameter]) -> None:
        """The post-set callback: apply the set the on-set callback accepted."""
        pending, self._pending = self._pending, None
        if pending is None:
            return
        new, staged = pending
        if set(new) - {prm.name for prm in changes}:     # not the set that was validated
            return
        self._apply({**self.values, **new}, new, staged)
        self.values.update(new)
        self.retunes += 1
        self.node.get_logger().info("retuned: " + ", ".join(f"{k} = {v}" for k, v in new.items()))
