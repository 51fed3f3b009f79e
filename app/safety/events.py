"""Named safety events: the vocabulary shared by checks, the table and the state machine.

The state machine knows these *types*, never their causes (design.md "Safety as data").
Each name is also the `type` of the Event emitted when it becomes active ("<name>") and the
detail of "safety_cleared" when it ends.
"""

from __future__ import annotations

HAND_LOST = "hand_lost"                  # no operator hand for hover_after_s
HAND_LOST_LONG = "hand_lost_long"        # ... still none after land_after_s
INPUT_STALE = "input_stale"              # no input frame/sample at all for hover_after_s
INPUT_STALE_LONG = "input_stale_long"    # ... still none after land_after_s
CONFIDENCE_LOW = "confidence_low"        # Control mode: operator hand score below min_confidence
DEPTH_INVALID = "depth_invalid"          # Control mode: the operator hand has no usable depth
LOOP_LAGGING = "loop_lagging"            # the loop's rate keeper reported "lagging" recently
LOOP_LAGGING_SUSTAINED = "loop_lagging_sustained"  # ... continuously for lag_sustained_s
LINK_LOST = "link_lost"                  # the vehicle link reported link_lost (until link_restored)
BATTERY_LOW = "battery_low"              # vehicle event or telemetry below battery_low_pct
GEOFENCE = "geofence"                    # telemetry outside max_altitude_m / max_distance_m
EMERGENCY_GESTURE = "emergency_gesture"  # an `emergency` binding fired (latched until landed)
VEHICLE_FAILSAFE = "vehicle_failsafe"    # the vehicle's own failsafe took over
TAKEOFF_TIMEOUT = "takeoff_timeout"      # no confirmation of the take-off in time (latched until landed)

EVENT_NAMES: tuple[str, ...] = (
    HAND_LOST, HAND_LOST_LONG, INPUT_STALE, INPUT_STALE_LONG, CONFIDENCE_LOW, DEPTH_INVALID,
    LOOP_LAGGING, LOOP_LAGGING_SUSTAINED, LINK_LOST, BATTERY_LOW, GEOFENCE, EMERGENCY_GESTURE,
    VEHICLE_FAILSAFE, TAKEOFF_TIMEOUT,
)
