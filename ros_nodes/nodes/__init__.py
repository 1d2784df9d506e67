"""The nodes, one file per role, each run as ``python -m ros_nodes.nodes.<file>`` (the
``ros2 run hybrid_tunnel NODE`` executables and the ``hybrid-tunnel-*`` console scripts start
them; :data:`ros_nodes.names.MODULES` maps a node's name to its file):

- :mod:`~ros_nodes.nodes.load_source` (``load_source``, managed): the simulated tunnel and
  balance;
- :mod:`~ros_nodes.nodes.aeroelastic_model` (``model``): the numerical substructure;
- :mod:`~ros_nodes.nodes.setpoint_publisher` (``setpoint_publisher``): the envelope guard and
  the command compensation;
- :mod:`~ros_nodes.nodes.motion_platform` (``platform``, managed): the simulated rig;
- :mod:`~ros_nodes.nodes.profile_player` (``profile_player``): a motion profile, feedforward;
- :mod:`~ros_nodes.nodes.supervisor` (``supervisor``): the run's state machine;
- :mod:`~ros_nodes.nodes.recorder` (``recorder``): every topic into the run's bag;
- :mod:`~ros_nodes.nodes.lockstep_clock` (``lockstep_clock``): simulated time on ``/clock``;
- :mod:`~ros_nodes.nodes.bag_player` (``bag_player``): a recorded run's inputs, step by step;
- :mod:`~ros_nodes.nodes.console` (``console``): the operator console's node (its web server,
  commands and page are :mod:`ros_nodes.console`).

A node holds no numerics and no policy: it declares its parameters, builds its stage with the
builder of :mod:`sim_core.hybrid`, converts messages and publishes what the stage returns. What
the nodes share and is not a node stays beside this folder in :mod:`ros_nodes` (``base``,
``tunables``, ``params``, ``wire_io``, ``names``, ``executor``, ``activation``,
``lifecycle_client``, ``supervisor_services``, ...).
"""
