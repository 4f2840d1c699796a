"""The message contract of the graph: topics, QoS and time stamps (see docs/contract.md).

Every lockstep topic is RELIABLE + KEEP_ALL + VOLATILE: a slow subscriber (a recorder,
the run monitor) holds the loop back instead of losing a message.
"""

from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)

CLOCK = "/clock"                                   # rosgraph_msgs/Clock, plant, every tick
JOINT_STATES = "wire/joint_states"                 # sensor_msgs/JointState, plant, every tick: true state
ADC = "dsp/adc"                                    # wire_interfaces/AdcSample, bridge, every sample
MEASURED_JOINT_STATES = "dsp/measured_joint_states"  # sensor_msgs/JointState, bridge, every sample
COMMAND = "controller/command"                     # wire_interfaces/ActuatorCommand, controller, every sample
PWM = "dsp/pwm"                                    # wire_interfaces/PwmCommand, bridge, every tick
EVERY_TICK = (CLOCK, JOINT_STATES, PWM)            # the topics that carry every tick, in order

# (position, velocity, effort) lengths of the two JointState topics: the plant's true state has all
# three for both joints, the DSP's measurement the positions only.
STATE_SHAPE = (2, 2, 2)
MEASUREMENT_SHAPE = (2, 0, 0)

NODE_NAMES = {"plant": "wire_plant", "bridge": "dsp_bridge", "controller": "wire_controller"}


def stamp(nanoseconds: int) -> Time:
    """builtin_interfaces/Time of an integer simulated time in ns (exact: no float rounding)."""
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def nanoseconds(time: Time) -> int:
    return time.sec * 1_000_000_000 + time.nanosec
