"""Bags in the rosbag2 layout (metadata.yaml + MCAP): reading and writing, CDR decoding,
the recorder and the player."""
