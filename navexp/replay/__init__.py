"""Replay of a logged run from its MCAP file alone (I/O layer): figures, animation, re-simulation."""
