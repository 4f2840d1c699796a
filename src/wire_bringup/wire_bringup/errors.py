"""The errors wire-sim turns into one line and exit status 2 (light: the CLI starts without the graph)."""


class BagError(RuntimeError):
    """A bag cannot be read: the message names the file and the reason in one line."""


class GraphError(RuntimeError):
    """The graph could not run: a node refused its parameters, died, or the run timed out."""
