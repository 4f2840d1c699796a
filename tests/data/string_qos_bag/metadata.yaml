rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 10000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 361
  topics_with_message_count:
  - topic_metadata:
      name: /clock
      type: rosgraph_msgs/msg/Clock
      serialization_format: cdr
      offered_qos_profiles: "- history: 2\n  depth: 10\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 0\n  liveliness_lease_duration:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: ''
    message_count: 50
  - topic_metadata:
      name: /wire/joint_states
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles: "- history: 2\n  depth: 10\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 0\n  liveliness_lease_duration:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: ''
    message_count: 50
  - topic_metadata:
      name: /dsp/adc
      type: wire_interfaces/msg/AdcSample
      serialization_format: cdr
      offered_qos_profiles: "- history: 2\n  depth: 10\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 0\n  liveliness_lease_duration:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: ''
    message_count: 50
  - topic_metadata:
      name: /dsp/measured_joint_states
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles: "- history: 2\n  depth: 10\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 0\n  liveliness_lease_duration:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: ''
    message_count: 50
  - topic_metadata:
      name: /controller/command
      type: wire_interfaces/msg/ActuatorCommand
      serialization_format: cdr
      offered_qos_profiles: "- history: 2\n  depth: 10\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 0\n  liveliness_lease_duration:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: ''
    message_count: 50
  - topic_metadata:
      name: /dsp/pwm
      type: wire_interfaces/msg/PwmCommand
      serialization_format: cdr
      offered_qos_profiles: "- history: 2\n  depth: 10\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 0\n  liveliness_lease_duration:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: ''
    message_count: 50
  - topic_metadata:
      name: /controller/status
      type: wire_interfaces/msg/ControllerStatus
      serialization_format: cdr
      offered_qos_profiles: "- history: 1\n  depth: 10\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 0\n  liveliness_lease_duration:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: ''
    message_count: 1
  - topic_metadata:
      name: /diagnostics
      type: diagnostic_msgs/msg/DiagnosticArray
      serialization_format: cdr
      offered_qos_profiles: "- history: 1\n  depth: 10\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 0\n  liveliness_lease_duration:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: ''
    message_count: 4
  - topic_metadata:
      name: /parameter_events
      type: rcl_interfaces/msg/ParameterEvent
      serialization_format: cdr
      offered_qos_profiles: "- history: 1\n  depth: 1000\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 0\n  liveliness_lease_duration:\n\
        \    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: ''
    message_count: 56
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - string_qos_bag_0.mcap
  files:
  - path: string_qos_bag_0.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 10000000
    message_count: 361
  custom_data:
    received: '{"/clock": 50, "/controller/command": 50, "/controller/status": 1,
      "/diagnostics": 4, "/dsp/adc": 50, "/dsp/measured_joint_states": 50, "/dsp/pwm":
      50, "/parameter_events": 56, "/wire/joint_states": 50}'
    lost: '{"/clock": 0, "/controller/command": 0, "/controller/status": 0, "/diagnostics":
      0, "/dsp/adc": 0, "/dsp/measured_joint_states": 0, "/dsp/pwm": 0, "/parameter_events":
      0, "/wire/joint_states": 0}'
  ros_distro: jazzy
