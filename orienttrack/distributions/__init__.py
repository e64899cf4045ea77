"""Orientation distributions sharing one interface (see :mod:`orienttrack.distributions.base`)."""
