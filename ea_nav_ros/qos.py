"""QoS settings the package's publishers and subscriptions share.

``QUIET_PUB`` / ``QUIET_SUB`` turn rclpy's default QoS event handlers off. With rclpy 7.1.6 and
rmw_fastrtps_cpp 8.4.3 the default handlers (incompatible-QoS and incompatible-type warnings)
keep a MultiThreadedExecutor's wait returning at once: the node's executor thread burnt ~90 % of
a core under 30 Hz camera input, ~5 % without them. A QoS mismatch still shows: the node
reports the input as missing in /diagnostics.

``LATCHED``: reliable, transient local, depth 1, for the goal the sim bridge publishes once
(late subscribers still get it).
"""

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['LATCHED', 'QUIET_PUB', 'QUIET_SUB']

# Use as create_publisher(..., **QUIET_PUB) / create_subscription(..., **QUIET_SUB).
QUIET_PUB = {'event_callbacks': PublisherEventCallbacks(use_default_callbacks=False)}
QUIET_SUB = {'event_callbacks': SubscriptionEventCallbacks(use_default_callbacks=False)}

LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
