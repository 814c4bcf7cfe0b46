"""The ``boundtrack`` command line."""
