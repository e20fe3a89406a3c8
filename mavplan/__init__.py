"""mavplan: survivability-maximising UAV mission planning (Park et al., VVCO) over MAVLink.

Units: the planner works in km in the local ENU tangent plane of the scenario's origin;
the wire and the mission files use metres and degrees (integer degE7 in MISSION_ITEM_INT).
"""

__version__ = "0.1.0"
