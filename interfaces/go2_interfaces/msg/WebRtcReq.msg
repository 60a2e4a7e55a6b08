# go2_interfaces/msg/WebRtcReq of go2_ros2_sdk (the driver's webrtc_req topic): same fields,
# names and types, so the same type hash. ea_nav_go2_relay sends StopMove (api_id 1003) with it.
int64 id
string topic
int64 api_id
string parameter
uint8 priority
