"""Observers that visualize a run. Planning never depends on them."""
