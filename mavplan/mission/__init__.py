"""The MAVLink mission model: items as MISSION_ITEM_INT carries them (:mod:`.items`), the
autopilot flavour (:mod:`.flavour`), a planned route built into a mission (:mod:`.builder`),
the layout per flavour (:mod:`.layout`) and the conversion to and from messages
(:mod:`.wire`). pymavlink constants only, no sockets.
"""
