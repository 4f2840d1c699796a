# The example plug-in laws in a run of the graph (docs/plugins.md):
#   wire-sim run --params examples/wire_sim_example_laws/graph.yaml --law example_pid
# controllers_dir is relative to this file's folder: the example's coefficient files.
wire_controller:
  ros__parameters:
    controllers_dir: controllers
