"""rclpy node of the live view: the contract topics, as the CDR bytes received, served to Foxglove
over its WebSocket protocol (the Foxglove SDK's server), so that a SIL run or the vehicle can be
watched live with the layout of ``config/foxglove/vortex_layout.json``."""
from __future__ import annotations

from functools import partial
from typing import Any

from vortex_msgs_py import contract as C
from vortex_msgs_py.bag import message_definition
from vortex_msgs_py.node import VortexNode
from vortex_msgs_py.parameters import Param
from vortex_msgs_py.runtime import run_node

from .recorder_node import TopicsParam

FOXGLOVE_PARAMS = (
    Param("host", "127.0.0.1", "the address the WebSocket server listens on (0.0.0.0 on the "
          "vehicle, to be reached from the team's laptop)"),
    Param("port", 8765, "its TCP port (Foxglove's default 8765; 0 = any free one)", low=0,
          high=65535),
    TopicsParam("topics", [t.name for t in C.RECORDED_TOPICS], "contract topics to serve "
                "(default: all that are recorded)"),
)


class FoxgloveNode(VortexNode):
    """Every topic of ``topics``, subscribed as the recorder does (reliable, latched ones
    transient local), is a Foxglove channel of the same full name with the ``ros2msg`` schema
    of its type (as in the bags), ``cdr`` encoding; each message received is logged on it with
    its receive time. Foxglove (desktop or web, "Open connection", ``ws://HOST:PORT``) decodes
    them as it decodes a bag."""

    PARAMS = FOXGLOVE_PARAMS
    DIAGNOSTICS = False

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("foxglove_bridge", self.PARAMS, **kwargs)
        import foxglove
        p = self.p
        self.server = foxglove.start_server(name="vortex", host=p["host"], port=p["port"])
        self.channels: dict[str, Any] = {}
        for name in p["topics"]:
            t = C.topic(name)
            full = self.resolve_topic_name(t.ros_name)
            schema = foxglove.Schema(name=t.type_name, encoding="ros2msg",
                                     data=message_definition(t.type_name).encode())
            self.channels[name] = foxglove.Channel(full, schema=schema, message_encoding="cdr")
            self.subscribe(t, partial(self.on_message, name), raw=True, every=True)
        self.get_logger().info(f"Foxglove: ws://{p['host']}:{self.server.port} "
                               f"({len(self.channels)} topics)")

    def on_message(self, name: str, data: bytes) -> None:
        self.channels[name].log(bytes(data), log_time=self.get_clock().now().nanoseconds)

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


def main(args=None) -> int:
    """Console script ``vortex-foxglove``."""
    return run_node(FoxgloveNode, "vortex-foxglove", args)
