"""The bag format's one error (light: wire-sim imports it without the MCAP libraries)."""


class BagError(RuntimeError):
    """A bag cannot be read: the message names the file and the reason in one line."""
