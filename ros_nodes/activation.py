"""The supervisor's hold on the managed nodes: their activation in order, and deactivation.

The managed nodes (:data:`ros_nodes.names.LIFECYCLE_NODES`, the load source and the platform,
which stand for hardware) are activated one after the other through their ``change_state``
services when a run starts, and deactivated (in reverse order) when a stop is over.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.node import Node

from ros_nodes import names


class ManagedNodes:
    """Lifecycle clients of the managed nodes a run requires."""

    def __init__(self, node: Node, required: Sequence[str]) -> None:
        self._clients = {
            name: node.create_client(ChangeState, f"{name}/change_state")
            for name in names.LIFECYCLE_NODES
            if name in required
        }
        self.pending: list[str] = []
        """Nodes still to activate (the first one is being activated)."""
        self.started_ns = 0
        self._done: Callable[[], None] = lambda: None
        self._failed: Callable[[str], None] = lambda reason: None

    def activate(
        self,
        inactive: Sequence[str],
        now_ns: int,
        done: Callable[[], None],
        failed: Callable[[str], None],
    ) -> None:
        """Activate ``inactive`` managed nodes in order; then ``done()``, or ``failed(reason)``."""
        self.pending = [name for name in names.LIFECYCLE_NODES if name in inactive]
        self.pending = [name for name in self.pending if name in self._clients]
        self.started_ns = now_ns
        self._done, self._failed = done, failed
        self._next()

    def cancel(self) -> None:
        self.pending = []

    def _next(self) -> None:
        if not self.pending:
            self._done()
            return
        name = self.pending[0]
        client = self._clients[name]
        if not client.service_is_ready():
            self.pending = []
            self._failed(f"activation of {name}: its change_state service is not available")
            return
        request = ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVATE))
        future = client.call_async(request)
        future.add_done_callback(lambda f, name=name: self._on_activated(name, f))

    def _on_activated(self, name: str, future: object) -> None:
        if not self.pending or self.pending[0] != name:
            return
        result = future.result()  # type: ignore[attr-defined]
        if result is None or not result.success:
            self.pending = []
            self._failed(f"activation of {name} failed")
            return
        self.pending.pop(0)
        self._next()

    def deactivate(self) -> None:
        """Deactivate every managed node whose service is up, in reverse order."""
        request = ChangeState.Request(transition=Transition(id=Transition.TRANSITION_DEACTIVATE))
        for name in reversed(names.LIFECYCLE_NODES):
            client = self._clients.get(name)
            if client is not None and client.service_is_ready():
                client.call_async(request)
