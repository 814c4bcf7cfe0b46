"""Experiments: runs written to disk, the paper's reproduction, comparison campaigns."""
