"""ROS 2 adapter: topic names, message types, QoS, frames and numpy <-> message conversions; not yet implemented."""
