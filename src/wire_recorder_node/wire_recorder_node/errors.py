"""The bag format's one error (light: wire-sim imports it without the MCAP libraries)."""

from wire_core.validation import ConfigError


class BagError(ConfigError):
    """A bag cannot be read: the message names the file and the reason in one line. A bad bag is
    bad input like a bad file of any kind (wire_sim.ConfigError catches it too)."""
