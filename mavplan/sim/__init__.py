"""mavplan's simulated vehicle and its test tooling, over real sockets on 127.0.0.1.

- :mod:`.vehicle` is the vehicle (:class:`~.vehicle.SimVehicle`, ``mavplan sitl``), with its
  :mod:`.commands`, :mod:`.telemetry` and :mod:`.flight` (kinematics);
- :mod:`.behaviour`, :mod:`.ardupilot` and :mod:`.px4` are what the autopilot it claims to be
  does (ArduCopter, ArduPlane, PX4 multicopter and fixed wing, as measured on their SITL);
- :mod:`.faults` holds its failure modes of the mission protocol (after QGroundControl's MockLink);
- :mod:`.relay` is a seeded lossy UDP relay; :mod:`.testkit` starts a vehicle and a link together.

It imports :mod:`mavplan.mavlink` and :mod:`mavplan.mission`, never the planner.
"""
