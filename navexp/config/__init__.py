"""Typed configuration of an experiment: the schema, its checks, the resource budget, the populated registries."""
