"""Setting and reading parameters of running nodes through their standard SetParameters and
GetParameters services (what ``ros2 param set|get /NODE NAME [VALUE]`` do).

A call's time is DDS discovery more than anything: the client's participant has to hear of the
node's. A run's participants announce themselves every 0.2 s (``domains.announce_often``), and the
client looks for the node's service every POLL instead of rclpy's 0.25 s sleeps, so a call that
finds its node costs the interpreter's start, one participant and the exchange of endpoints
(0.1-0.2 s: Fast DDS answers a request for discovery data after 100 ms). It waits
FIND_TIMEOUT for the node on a domain whose graph lock a process of this machine holds (a run or
a replay going, or starting: on a loaded machine its discovery can take seconds),
HELD_FIND_TIMEOUT on a domain held without it (a test session: a graph of nodes started by hand
may be there), and UNCLAIMED_FIND_TIMEOUT (four announcements of a run) on a domain nobody here
holds, where only a graph elsewhere can be.

Finding the service is not enough for an answer: the node may not have matched the client's
response reader yet, and rmw_fastrtps drops a response sent before it has (it waits the response
writer's max_blocking_time, 100 ms, then logs "client will not receive response"), so on a loaded
machine a request can be carried out and its answer lost. Before its first request a client sends
an empty one (no parameter: it reads or changes nothing) every RESEND until one is answered; the
request itself then goes once, its answer sure to come back.
"""

import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.signals import SignalHandlerOptions

from wire_core.validation import ConfigError

from . import domains

# A call returns as soon as it is answered; the timeouts bound only a graph that is not there or
# does not answer, and leave room for a loaded machine (a run's process that keeps pace with the
# wall clock on a busy core can take seconds to discover a new participant and answer it).
FIND_TIMEOUT = 20.0           # s to find a node on a domain a run or a replay of this machine is on
HELD_FIND_TIMEOUT = 5.0       # s to find it on a domain held by a process of this machine, no graph lock
UNCLAIMED_FIND_TIMEOUT = 0.8  # s to find it on a domain nobody here holds
ANSWER_TIMEOUT = 20.0         # s for a found node to answer
POLL = 0.01                   # s between two looks for the node's service
RESEND = 0.25                 # s between two empty requests of a client's handshake


class ParameterClient:
    """Parameter calls to the nodes of one domain through one node of its own (discovery once).
    The node has no parameter services and no /rosout publisher: fewer endpoints to discover."""

    def __init__(self, domain_id: int):
        self.domain_id = domain_id
        self.find_timeout = (FIND_TIMEOUT if domains.graph_held(domain_id) else
                             HELD_FIND_TIMEOUT if domains.holder(domain_id) is not None else UNCLAIMED_FIND_TIMEOUT)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("wire_sim_parameters", context=self.context,
                                      start_parameter_services=False, enable_rosout=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.clients = {}

    def found(self, client) -> bool:
        """True once ``client``'s service is there, False after find_timeout."""
        deadline = time.monotonic() + self.find_timeout
        while not client.service_is_ready():
            if time.monotonic() >= deadline:
                return False
            time.sleep(POLL)
        return True

    def service(self, node_name: str, service_type, service: str):
        """The client of /node_name/service once the node is found (ConfigError if it is not)."""
        key = (node_name, service)
        if key not in self.clients:
            client = self.node.create_client(service_type, f"/{node_name}/{service}")
            if not self.found(client):
                raise ConfigError(f"no {node_name} on ROS_DOMAIN_ID {self.domain_id} (is wire-sim run going?)")
            self.handshake(node_name, client, service_type)
            self.clients[key] = client
        return self.clients[key]

    def handshake(self, node_name: str, client, service_type) -> None:
        """An empty request every RESEND until one of them is answered (ConfigError after
        ANSWER_TIMEOUT): the node can answer this client from then on. Every request stays pending
        until then: a node that serves its requests slowly (a paced composed run, one executor
        callback per pass) answers the first ones first, and a client that dropped each request
        at its resend waited for ever."""
        deadline = time.monotonic() + ANSWER_TIMEOUT
        pending = []
        try:
            while True:
                pending.append(client.call_async(service_type.Request()))
                resend = min(time.monotonic() + RESEND, deadline)
                while time.monotonic() < resend:
                    self.executor.spin_once(timeout_sec=max(0.0, min(POLL, resend - time.monotonic())))
                    if any(future.done() for future in pending):
                        return
                if time.monotonic() >= deadline:
                    raise ConfigError(f"{node_name} did not answer within {ANSWER_TIMEOUT:g} s")
        finally:
            for future in pending:
                if not future.done():
                    client.remove_pending_request(future)

    def call(self, node_name: str, service_type, service: str, request):
        """One call of /node_name/service; the response."""
        future = self.service(node_name, service_type, service).call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=ANSWER_TIMEOUT)
        if not future.done():
            raise ConfigError(f"{node_name} did not answer within {ANSWER_TIMEOUT:g} s")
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
        """Destroys the participant (the graph's participants are told it is gone)."""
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
