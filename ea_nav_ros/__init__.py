"""ea_nav's ROS 2 layer: the rclpy node, the simulator bridge, bag replay and CDR conversion.

Importing this package does not import rclpy; its modules do.
"""
