"""rclpy glue shared by the wire actuator nodes (the physics and control live in wire_core)."""
