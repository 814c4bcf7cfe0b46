"""``python -m boundtrack`` is the ``boundtrack`` command."""

from boundtrack.cli.main import main

if __name__ == "__main__":  # not when a worker process imports this module as its ``__mp_main__``
    raise SystemExit(main())
