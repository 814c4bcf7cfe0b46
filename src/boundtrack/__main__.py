"""``python -m boundtrack`` is the ``boundtrack`` command."""

from boundtrack.cli.main import main

raise SystemExit(main())
