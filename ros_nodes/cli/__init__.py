"""The ``hybrid-tunnel`` command line: one module per subcommand, numerics in ``sim_core``."""
