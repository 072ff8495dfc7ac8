"""The ROS 2 side: the nodes (simulator, navigator, recogniser) and the helpers they share
(QoS profiles, topic names, message conversions, process and shutdown handling)."""
