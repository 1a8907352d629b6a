"""The live view (issue 19, item 6): vortex-foxglove serves the contract topics over Foxglove's
WebSocket protocol, checked with a client written here from the protocol's specification (the
handshake with the ``foxglove.sdk.v1`` subprotocol, the server's JSON ``advertise``, a
``subscribe``, binary message-data frames) against messages a plain publisher sends; and the
layout shipped in config/foxglove/ names only topics of the contract."""
from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from vortex_msgs_py import contract as C
from vortex_msgs_py import convert as V
from vortex_sim.foxglove_node import FoxgloveNode
from conftest import REPO

LAYOUT = REPO / "config" / "foxglove" / "vortex_layout.json"


class WsClient:
    """The smallest WebSocket client (RFC 6455) Foxglove's protocol needs."""

    def __init__(self, port: int, protocol: str = "foxglove.sdk.v1") -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {protocol}"
                           "\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.sock.recv(1)
        self.response = head.decode()
        self.buf = b""

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def recv(self) -> tuple[int, bytes]:
        """(opcode, payload) of the next frame (the server's frames are not masked)."""
        b0, b1 = self._read(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", self._read(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", self._read(8))[0]
        return b0 & 0x0F, self._read(n)

    def send_text(self, text: str) -> None:
        data, mask = text.encode(), os.urandom(4)
        n = len(data)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else
                                bytes([0x80 | 126]) + struct.pack(">H", n))
        self.sock.sendall(head + mask + bytes(b ^ mask[k % 4] for k, b in enumerate(data)))

    def close(self) -> None:
        try:
            self.sock.sendall(bytes([0x88, 0x80]) + os.urandom(4))    # a close frame, masked
        except OSError:
            pass
        self.sock.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_client_gets_the_topics_with_their_schemas_and_the_messages_as_published(ros):
    port = free_port()
    bridge = ros.add(FoxgloveNode(context=ros.context, parameter_overrides=[
        Parameter("port", value=port),
        Parameter("topics", value=[C.ODOMETRY.name, C.MISSION_STATE.name])]))
    pub = ros.add(Node("estimator", context=ros.context))
    odom = pub.create_publisher(C.ODOMETRY.msg_type, C.ODOMETRY.name, 10)
    state = pub.create_publisher(C.MISSION_STATE.msg_type, C.MISSION_STATE.name,
                                 C.MISSION_STATE.qos)
    assert ros.spin_until(lambda: odom.get_subscription_count() >= 1, 10.0)
    ws = WsClient(port)
    try:
        assert " 101 " in ws.response.splitlines()[0], ws.response
        assert "foxglove.sdk.v1" in ws.response
        channels: dict[str, dict] = {}
        end = time.monotonic() + 10
        while len(channels) < 2 and time.monotonic() < end:
            op, data = ws.recv()
            if op == 1:
                msg = json.loads(data)
                if msg["op"] == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
        assert set(channels) == {"/odometry", "/supervisor/mission_state"}, channels
        ch = channels["/odometry"]
        assert ch["encoding"] == "cdr" and ch["schemaName"] == "nav_msgs/msg/Odometry"
        assert ch["schemaEncoding"] == "ros2msg" and "geometry_msgs/PoseWithCovariance" in \
            ch["schema"]
        ws.send_text(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 7, "channelId": ch["id"]}]}))
        ros.spin_for(0.5)
        eta, nu = (1.0, -2.0, 0.5, 0.0, 0.0, 0.3), (0.2, 0.0, 0.0, 0.0, 0.0, 0.01)
        for k in range(5):
            odom.publish(V.odometry_msg(1_000_000_000 + k * 20_000_000, eta, nu))
            state.publish(V.mission_state_msg("Idle"))            # not subscribed: not sent
        got = []
        end = time.monotonic() + 10
        while len(got) < 5 and time.monotonic() < end:
            ros.spin_for(0.05)
            ws.sock.settimeout(0.05)
            try:
                op, data = ws.recv()
            except (socket.timeout, TimeoutError):
                continue
            if op == 2 and data[0] == 0x01:                   # message data
                sub, _log_time = struct.unpack_from("<IQ", data, 1)
                assert sub == 7
                got.append(deserialize_message(data[13:], C.ODOMETRY.msg_type))
        assert len(got) == 5
        stamps = [V.odometry_from_msg(m).t_ns for m in got]
        assert stamps == [1_000_000_000 + k * 20_000_000 for k in range(5)]
        np.testing.assert_allclose(V.odometry_from_msg(got[-1]).eta, eta, atol=1e-12)
    finally:
        ws.close()
    assert bridge.received[C.ODOMETRY.name] == 5


def panels(node) -> list[str]:
    """The panel ids of a layout tree (a mosaic of 'first'/'second' splits, or a leaf id)."""
    if isinstance(node, str):
        return [node]
    return panels(node["first"]) + panels(node["second"])


def topics_in(value) -> set[str]:
    if isinstance(value, dict):
        keys = {k for k in value if k.startswith("/")}
        return keys.union(*(topics_in(v) for v in value.values()))
    if isinstance(value, list):
        return set().union(*(topics_in(v) for v in value)) if value else set()
    if isinstance(value, str) and value.startswith("/"):
        return {value.split(".")[0]}
    return set()


def test_the_layout_shows_the_mission_with_contract_topics_only():
    layout = json.loads(LAYOUT.read_text())
    ids = panels(layout["layout"])
    assert len(ids) == len(set(ids)) and set(ids) <= set(layout["configById"])
    kinds = {i.split("!")[0] for i in ids}
    assert {"3D", "Plot", "StateTransitions", "DiagnosticSummary"} <= kinds
    used = topics_in(layout["configById"])
    assert used and used <= set(C.TOPICS_BY_NAME), used - set(C.TOPICS_BY_NAME)
    for want in ("/world/markers", "/odometry", "/supervisor/mission_state",
                 "/supervisor/control_mode", "/thrusters/forces", "/diagnostics"):
        assert want in used, want
