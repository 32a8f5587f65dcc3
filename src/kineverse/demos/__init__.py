"""Runnable demonstrations of Kineverse (``kineverse demo NAME``)."""
