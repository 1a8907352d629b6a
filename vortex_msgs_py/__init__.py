"""The ROS 2 adapter, not a messages package (the stack uses standard message types): the topic
contract (names, types, QoS, frames), numpy <-> message codecs, the node list and the node
base. The one place that knows how a domain value becomes a ROS message and back."""
