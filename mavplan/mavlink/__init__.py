"""The MAVLink link layer: connections, the mission transfer client, vehicle commands, the
simulated vehicle (the SITL link), its failure modes, and a lossy UDP relay for tests.

One module, one job:

- :mod:`.connection` opens a pymavlink connection (MAVLink 2) and finds the autopilot;
- :mod:`.results` names every outcome of a transfer (:class:`TransferResult`) and its error;
- :mod:`.transfer` is the ground-station side of the mission protocol (upload, download, clear,
  set-current for MISSION, FENCE and RALLY);
- :mod:`.compare` compares two missions as the wire carries them (read-back verification);
- :mod:`.layout` adapts a mission file's items to the vehicle's flavour (PX4 has no home item);
- :mod:`.commands` sends COMMAND_LONG (arm, AUTO, MISSION_START) with COMMAND_ACK retries;
- :mod:`.vehicle` is the simulated fixed-wing vehicle; :mod:`.flight` its kinematics;
  :mod:`.modes` the flight-mode numbers; :mod:`.faults` its failure modes;
- :mod:`.relay` is a seeded lossy UDP relay on 127.0.0.1;
- :mod:`.testkit` has sample missions and a vehicle + link started and stopped together, for
  tests and benchmarks.

The link layer knows missions and messages, not planning: nothing here imports the planner.
"""
