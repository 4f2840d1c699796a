"""wire_container: the plant, bridge and controller nodes composed in one process.

    ros2 run wire_bringup wire_container --ros-args --params-file config/wire_actuator.yaml

The same node classes, names, topics, QoS, parameters and services as the three executables,
in one rclpy context, ticked by ``wire_graph.composition.Container``; any other process of the
domain (a recorder, ``ros2 topic echo``, ``wire-sim switch``) sees the same graph. Observers in
other processes are declared as usual with ``lockstep_observers``.
"""

import sys

import rclpy
from rclpy.signals import SignalHandlerOptions

from wire_core.validation import ConfigError
from wire_graph.composition import Container
from wire_graph.runtime import stop_on_signals

from .graph import node_classes


def main(argv=None) -> None:
    container = None
    stopped = False

    def stop():
        nonlocal stopped
        stopped = True
        if container is not None:
            container.stop()

    with stop_on_signals(stop, ignore_after=True):   # no KeyboardInterrupt inside rclpy's C++ or the exit
        rclpy.init(args=sys.argv if argv is None else argv, signal_handler_options=SignalHandlerOptions.NO)
        try:
            container = Container(node_classes())
            if stopped:
                container.stop()
            container.run()
        except ConfigError as error:
            print(error, file=sys.stderr, flush=True)
            sys.exit(2)
        finally:
            if container is not None:
                container.destroy()
            rclpy.try_shutdown()


if __name__ == "__main__":
    main()
