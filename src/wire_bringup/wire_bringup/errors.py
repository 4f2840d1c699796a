"""The graph's error wire-sim turns into one line and exit status 2 (light: the CLI starts without the
graph); a bag's is ``wire_recorder_node.errors.BagError``."""


class GraphError(RuntimeError):
    """The graph could not run: a node refused its parameters, died, or the run timed out."""
