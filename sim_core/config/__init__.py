"""Configuration on the ground floor: the typed, frozen, validated schema and what needs no part.

:mod:`~sim_core.config.schema` (``Validated`` dataclasses, ``param``, YAML and mapping I/O),
:mod:`~sim_core.config.node_options` (the nodes' own options) and
:mod:`~sim_core.config.specimen` (the run config's ``specimen`` section). The run config itself
assembles the parts' sections and so sits above them, in :mod:`sim_core.run_config`. The schema
imports only :mod:`sim_core.errors`; the node options the run modes, the specimen the beam config.
"""
