"""Setting and reading a parameter of a running node through its standard SetParameters and
GetParameters services (what ``ros2 param set|get /NODE NAME [VALUE]`` do)."""

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rcl_interfaces.msg import Parameter as ParameterMessage
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.signals import SignalHandlerOptions

from wire_core.validation import ConfigError

TIMEOUT = 10.0  # s to find the node and get its answer


def _call(domain_id: int, node_name: str, service_type, service: str, request):
    """One call of /node_name/service on the domain; the response."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("wire_sim_parameters", context=context)
        client = node.create_client(service_type, f"/{node_name}/{service}")
        if not client.wait_for_service(timeout_sec=TIMEOUT):
            raise ConfigError(f"/{node_name} not found on ROS_DOMAIN_ID {domain_id}")
        future = client.call_async(request)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        if not future.done():
            raise ConfigError(f"/{node_name} did not answer within {TIMEOUT:g} s")
        return future.result()
    finally:
        rclpy.try_shutdown(context=context)


def set_parameter(domain_id: int, node_name: str, name: str, value) -> str | None:
    """Set ``name`` of ``/node_name``; returns None on success, else the node's reason."""
    message: ParameterMessage = Parameter(name, value=value).to_parameter_msg()
    result = _call(domain_id, node_name, SetParameters, "set_parameters",
                   SetParameters.Request(parameters=[message])).results[0]
    return None if result.successful else result.reason


def get_parameter(domain_id: int, node_name: str, name: str):
    """The current value of ``name`` of ``/node_name`` (None if it is not set)."""
    values = _call(domain_id, node_name, GetParameters, "get_parameters", GetParameters.Request(names=[name])).values
    return parameter_value_to_python(values[0]) if values else None
