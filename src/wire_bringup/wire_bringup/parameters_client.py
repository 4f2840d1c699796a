"""Setting and reading parameters of running nodes through their standard SetParameters and
GetParameters services (what ``ros2 param set|get /NODE NAME [VALUE]`` do)."""

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.signals import SignalHandlerOptions

from wire_core.validation import ConfigError

TIMEOUT = 10.0  # s to find the node and get its answer


class ParameterClient:
    """Parameter calls to the nodes of one domain through one node of its own (discovery once)."""

    def __init__(self, domain_id: int):
        self.domain_id = domain_id
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("wire_sim_parameters", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.clients = {}

    def call(self, node_name: str, service_type, service: str, request):
        """One call of /node_name/service; the response."""
        key = (node_name, service)
        if key not in self.clients:
            self.clients[key] = self.node.create_client(service_type, f"/{node_name}/{service}")
        client = self.clients[key]
        if not client.wait_for_service(timeout_sec=TIMEOUT):
            raise ConfigError(f"/{node_name} not found on ROS_DOMAIN_ID {self.domain_id}")
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        if not future.done():
            raise ConfigError(f"/{node_name} did not answer within {TIMEOUT:g} s")
        return future.result()

    def set(self, node_name: str, name: str, value) -> str | None:
        """Set ``name`` of ``/node_name``; returns None on success, else the node's reason."""
        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        result = self.call(node_name, SetParameters, "set_parameters", request).results[0]
        return None if result.successful else result.reason

    def get(self, node_name: str, name: str):
        """The current value of ``name`` of ``/node_name`` (None if it is not set)."""
        values = self.call(node_name, GetParameters, "get_parameters", GetParameters.Request(names=[name])).values
        return parameter_value_to_python(values[0]) if values else None

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> "ParameterClient":
        return self

    def __exit__(self, *_exc) -> None:
        self.close()


def set_parameter(domain_id: int, node_name: str, name: str, value) -> str | None:
    """One SetParameters call (ParameterClient.set) from a client of its own."""
    with ParameterClient(domain_id) as client:
        return client.set(node_name, name, value)
