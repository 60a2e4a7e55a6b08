"""Tools that make and inspect recordings: the synthetic corridor bag (`synthetic`), the
public-dataset layouts (`layouts`) and small ROS 1 bags in those layouts (`ros1_layout_bag`).

They sit above `msg_adapters` (the ROS-free data plane: decoding and bag I/O) because they
render scenes and have command lines of their own.
"""
