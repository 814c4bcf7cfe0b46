"""The version of boundtrack: the one place it is written (pyproject.toml reads it; CITATION.cff and
CHANGELOG.md repeat it, and tests/test_release.py checks that they agree)."""

__version__ = "0.2.0"
