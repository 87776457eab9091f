"""The ``founder-gym`` command line."""
