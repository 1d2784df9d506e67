"""The run launcher: every node as its own process, a bounded start, a clean stop, a summary.

:func:`launch` does, in order:

1. reserves a ROS domain id (``--domain-id`` or a free one, see :func:`reserve_domain_id`) and
   builds the child environment: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, that
   ``ROS_DOMAIN_ID``, one BLAS thread per process (numpy's threaded BLAS thrashes 2 cores);
2. writes one ``--params-file`` for all nodes and starts each node as
   ``python -m ros_nodes.<module> --ros-args --params-file FILE`` in its own session (a Ctrl-C in
   the terminal reaches only the launcher, which then stops the nodes in order);
3. waits, bounded, until every node is in the graph and the supervisor is up (the error names the
   missing nodes), then arms and starts the run through ``/supervisor/arm`` and ``/start``;
4. runs for the duration (wall time in realtime; in lockstep until the lockstep clock reports its
   ``n`` steps done), then ``/supervisor/stop`` and waits for ``done`` (bounded);
5. stops the nodes with SIGINT (the recorder last, so the bag holds everything), escalating to
   SIGKILL after a bounded wait (a node killed so first writes its threads' stacks to its log),
   and reports a node that died early with its exit code;
6. reads the bag and writes ``summary.json`` and PNG plots into it (:mod:`ros_nodes.run_report`).

Exit code: 0 when the run ended ``done`` and every node exited 0; 1 on a fault, a node death or a
node that had to be killed; 6 when an e-stop ended it (``estopped``, the caller named in the
reason); 7 when it ended ``done`` but its own estimate of its error is beyond
``fidelity.tolerance`` (the summary's ``fidelity``, flagged ``OUT OF TOLERANCE``); 130 on Ctrl-C /
SIGTERM: a running run is stopped as at its end (``/supervisor/stop``, back to neutral, waited for
until ``done``, reason ``interrupted (Ctrl-C): ...``), then the same orderly shutdown; a second
signal during that stop brakes with the e-stop.

Transport (:mod:`.transport`): every node, and the launcher's own rclpy node, gets a Fast DDS
profile binding loopback and shared memory only (``--peers`` and ``--interface``: also that
interface), so nothing on the network reaches a single-machine run; :mod:`.firewall` prints the
host rules that keep a distributed run to its peers.

The modules, by what they do: :mod:`.domains` (domain leases, the node environment),
:mod:`.processes` (start and stop of node processes), :mod:`.params_file` (the run's options and
its parameters file), :mod:`.client` (the launcher's rclpy node, the supervisor's services),
:mod:`.phases` (the run's phases), :mod:`.orchestration` (the whole run and its exit code),
:mod:`.transport` (the Fast DDS profile), :mod:`.firewall` (nftables rules), :mod:`.errors`.
"""

from ros_nodes.launcher.client import SupervisorClient
from ros_nodes.launcher.domains import (
    DOMAIN_RANGE,
    LOCK_DIR,
    DomainLease,
    node_environment,
    reserve_domain_id,
)
from ros_nodes.launcher.errors import NodeDied, RunError
from ros_nodes.launcher.orchestration import ESTOPPED_EXIT_CODE, launch
from ros_nodes.launcher.params_file import (
    CONTROL_PATH,
    OBSERVER_RT_PRIORITY,
    PLATFORM_RT_BOOST,
    WAKE_INTERVALS_S,
    RunOptions,
    run_params,
)
from ros_nodes.launcher.phases import Launch
from ros_nodes.launcher.processes import (
    STACK_DUMP_WAIT_S,
    NodeProcess,
    kill_with_stack_dump,
    node_command,
    start_node,
    stop_nodes,
    tail,
)

__all__ = [
    "CONTROL_PATH",
    "DOMAIN_RANGE",
    "ESTOPPED_EXIT_CODE",
    "LOCK_DIR",
    "OBSERVER_RT_PRIORITY",
    "PLATFORM_RT_BOOST",
    "STACK_DUMP_WAIT_S",
    "WAKE_INTERVALS_S",
    "DomainLease",
    "Launch",
    "NodeDied",
    "NodeProcess",
    "RunError",
    "RunOptions",
    "SupervisorClient",
    "kill_with_stack_dump",
    "launch",
    "node_command",
    "node_environment",
    "reserve_domain_id",
    "run_params",
    "start_node",
    "stop_nodes",
    "tail",
]
