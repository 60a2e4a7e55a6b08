"""The one exception the message adapters raise."""


class AdapterError(ValueError):
    """A ROS message (rclpy or rosbags) could not be converted.

    The message always starts with the offending field, e.g. ``Image.step: ...``, and says what
    was found, so a node can log it as is and keep running.
    """
