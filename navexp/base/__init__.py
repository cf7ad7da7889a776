"""Shared foundations of every layer: the variant registries, run statuses, stop requests (no I/O)."""
