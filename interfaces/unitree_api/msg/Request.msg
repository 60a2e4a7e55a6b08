# unitree_api/msg/Request of unitree_ros2 (/api/sport/request): same fields, same type hash.
RequestHeader header
string parameter
uint8[] binary
