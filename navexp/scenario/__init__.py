"""Scenes to run in (numerical core): layouts of unknown obstacles and generated known-obstacle scenes."""
