"""Bags: rosbag2 directories holding one MCAP file, written, read, checked and repaired.

As the ``mcap`` Python package keeps its writer and reader in modules of those names:

- :mod:`~msgs_py.bag.layout`: what a bag is on disk (``metadata.yaml``, the MCAP profile, the run
  provenance's record and attachment names), shared by the modules below;
- :mod:`~msgs_py.bag.writer`: the bag writer (:class:`~msgs_py.bag.writer.BagWriter`, a bag
  directory; :class:`~msgs_py.bag.writer.BagStreamWriter`, its MCAP file on a stream), which
  survives SIGKILL;
- :mod:`~msgs_py.bag.mcap_writer`: the chunked MCAP writer under it, whose memory stays flat
  however long it records (:class:`~msgs_py.bag.mcap_writer.McapStreamWriter`);
- :mod:`~msgs_py.bag.reader`: the bag reader: messages decoded with their log and publish times,
  even from a killed writer's file; the run's provenance and config; the control topics' bytes;
- :mod:`~msgs_py.bag.arrays`: a recorded run as numpy arrays aligned by stamp (the replay's and
  the identifications' input);
- :mod:`~msgs_py.bag.scan`: record-level reading of a damaged MCAP file (truncation, corrupt
  chunks, broken framing);
- :mod:`~msgs_py.bag.repair`: the check of a bag and the recovery of its readable part
  (``hybrid-tunnel bag check|recover``).

Import a module, not this package: it imports nothing. Never rclpy; imports :mod:`msgs_py` and
:mod:`sim_core`.
"""
