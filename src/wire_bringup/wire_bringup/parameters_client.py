"""Setting a parameter of a running node through its standard SetParameters service
(what ``ros2 param set /NODE NAME VALUE`` does)."""

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rcl_interfaces.msg import Parameter as ParameterMessage
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from wire_core.validation import ConfigError

TIMEOUT = 10.0  # s to find the node and get its answer


def set_parameter(domain_id: int, node_name: str, name: str, value) -> str | None:
    """Set ``name`` of ``/node_name``; returns None on success, else the node's reason."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("wire_sim_parameters", context=context)
        client = node.create_client(SetParameters, f"/{node_name}/set_parameters")
        if not client.wait_for_service(timeout_sec=TIMEOUT):
            raise ConfigError(f"/{node_name} not found on ROS_DOMAIN_ID {domain_id}")
        message: ParameterMessage = Parameter(name, value=value).to_parameter_msg()
        future = client.call_async(SetParameters.Request(parameters=[message]))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        if not future.done():
            raise ConfigError(f"/{node_name} did not answer within {TIMEOUT:g} s")
        result = future.result().results[0]
        return None if result.successful else result.reason
    finally:
        rclpy.try_shutdown(context=context)
