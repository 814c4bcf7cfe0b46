"""Figures. The only package that imports matplotlib; functions draw on given Axes and return artists."""
