"""Drive another node's lifecycle from a client that spins its own executor (the platform
identifier): activate or deactivate it, read its state, each bounded in time."""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node

from ros_nodes.launcher.errors import RunError

SpinUntil = Callable[[Callable[[], bool], float], bool]
"""``spin_until(done, timeout_s)``: spin until ``done()`` or the timeout; whether it is done."""


class LifecycleClient:
    """The ``change_state`` and ``get_state`` services of the managed node ``target``."""

    def __init__(self, node: Node, target: str, spin_until: SpinUntil) -> None:
        self._node, self._target, self._spin_until = node, target, spin_until

    def transition(self, name: str, timeout_s: float) -> bool:
        """Activate or deactivate the node; False when it offers no lifecycle (or is already
        active, someone else's: left so at the end)."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        client = self._node.create_client(ChangeState, f"{self._target}/change_state")
        service = client.service_name
        try:
            if not self._spin_until(client.service_is_ready, min(timeout_s, 5.0)):
                return False
            request = ChangeState.Request()
            request.transition.id = (
                Transition.TRANSITION_ACTIVATE
                if name == "activate"
                else Transition.TRANSITION_DEACTIVATE
            )
            future = client.call_async(request)
            if not self._spin_until(future.done, timeout_s) or not future.result().success:
                if name == "activate" and self.state(timeout_s) == "active":
                    return False  # already active (someone else's): leave it so at the end
                raise RunError(f"{service}: {name} failed (is the platform configured?)")
            return True
        finally:
            self._node.destroy_client(client)

    def state(self, timeout_s: float) -> str:
        """The node's lifecycle state label, "" when it does not answer."""
        from lifecycle_msgs.srv import GetState

        client = self._node.create_client(GetState, f"{self._target}/get_state")
        try:
            if not self._spin_until(client.service_is_ready, min(timeout_s, 5.0)):
                return ""
            future = client.call_async(GetState.Request())
            if not self._spin_until(future.done, timeout_s) or future.result() is None:
                return ""
            return str(future.result().current_state.label)
        finally:
            self._node.destroy_client(client)
