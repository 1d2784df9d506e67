"""What a bag is on disk, the names its writer, reader and repair share.

A bag is a directory ``<name>/`` holding ``metadata.yaml`` (rosbag2 version 9, ``storage_identifier:
mcap``) and one file ``<name>_0.mcap``. The MCAP file has profile ``ros2``; one schema per message
type, named ``pkg/msg/Type``, encoding ``ros2msg``, data the complete definition of
:mod:`msgs_py.schemas`; one channel per topic, message encoding ``cdr``, channel metadata
``offered_qos_profiles`` (YAML list, metadata version 9 form) and ``topic_type_hash`` (RIHS01), as
rosbag2 Jazzy writes them. A message's ``log_time`` is the caller's ``stamp_ns`` (the receive time,
on the recorder's clock), ``publish_time`` the send time when known.

Run provenance is stored in the MCAP file itself, at open: a metadata record
``hybrid_tunnel`` (:data:`RUN_METADATA_NAME`: software version, sha256 of the config) and the
config text as attachment ``config.yaml`` (:data:`CONFIG_ATTACHMENT`). On close, a ``rosbag2``
metadata record (``serialized_metadata``, ``ROS_DISTRO``) is added as rosbag2 does.
``metadata.yaml`` carries the same provenance in ``custom_data``.
"""

from __future__ import annotations

from typing import Final

METADATA_FILE: Final = "metadata.yaml"
ROSBAG2_VERSION: Final = 9
ROS_DISTRO: Final = "jazzy"
PROFILE: Final = "ros2"
RUN_METADATA_NAME: Final = "hybrid_tunnel"
CONFIG_ATTACHMENT: Final = "config.yaml"
