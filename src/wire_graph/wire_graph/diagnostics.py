"""diagnostic_msgs/DiagnosticArray on /diagnostics, one status per node, on simulated time."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

TOPIC = "/diagnostics"
PERIOD = 0.5  # s of simulated time between two reports of a node

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def report(stamp, name: str, level: bytes, message: str, values: dict) -> DiagnosticArray:
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id="wire_actuator",
                              values=[KeyValue(key=key, value=f"{value:.6g}" if isinstance(value, float)
                                               else str(value)) for key, value in values.items()])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array
