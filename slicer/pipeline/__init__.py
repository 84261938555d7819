"""Orchestration: the Frame and its resolver, scenes and their keys, pyvista's conventions, the front door."""
