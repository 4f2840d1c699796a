"""Example plug-in laws for wire-sim (docs/plugins.md)."""
