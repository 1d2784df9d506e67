"""The page's commands to the supervisor: queued by the web server's thread, carried out on the
console node's executor through the supervisor's services (which refuse them as they would from
the command line), each answered to its page with a reply frame."""

from __future__ import annotations

import queue
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from std_srvs.srv import Trigger

from msgs_py import console_protocol as protocol
from msgs_py import topics

Reply = Callable[[str], None]


class CommandRelay:
    """Commands from the pages in, service calls out, replies back (module docstring)."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._commands: queue.SimpleQueue[tuple[protocol.Command, Reply]] = queue.SimpleQueue()
        self._clients = {
            service: node.create_client(Trigger, topics.relative(service))
            for service in protocol.COMMAND_SERVICES.values()
        }

    def put(self, command: protocol.Command, reply: Reply) -> None:
        """Queue a command (any thread)."""
        self._commands.put((command, reply))

    def run(self) -> None:
        """Call the service of every queued command (the node's executor)."""
        while not self._commands.empty():
            command, reply = self._commands.get_nowait()
            client = self._clients[command.service]
            self._node.get_logger().info(f"console: {command.name} requested from the page")
            if not client.service_is_ready():
                reply(
                    protocol.reply_frame(
                        command.name, command.request_id, False, "supervisor not reachable"
                    )
                )
                continue
            future = client.call_async(Trigger.Request())
            future.add_done_callback(
                lambda done, command=command, reply=reply: reply(_answer(command, done))
            )


def _answer(command: protocol.Command, done: Any) -> str:
    result = done.result()
    return protocol.reply_frame(
        command.name, command.request_id, bool(result.success), str(result.message)
    )
