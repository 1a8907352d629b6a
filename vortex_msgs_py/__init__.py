"""ROS 2 adapter: topic contract (names, types, QoS, frames), numpy <-> message codecs, the node list and the node base."""
