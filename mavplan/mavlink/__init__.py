"""The ground-station side of the wire: MAVLink connections, the mission protocol, commands.

One module, one job:

- :mod:`.connection` opens a pymavlink connection (MAVLink 2) and finds the autopilot on it;
- :mod:`.dialect` generates and loads the mavplan dialect (common.xml plus THREAT);
- :mod:`.signing` sets up MAVLink 2 signing and checks what is received;
- :mod:`.results` names every outcome of a transfer (:class:`~.results.TransferResult`);
- :mod:`.retry` and :mod:`.exchange`: the resend timing and the exchanges of a transfer;
- :mod:`.transfer` is the mission protocol's client (:class:`~.transfer.MissionClient`:
  upload, download, clear, set-current for MISSION, FENCE and RALLY);
- :mod:`.compare` compares missions as the wire carries them (read-back verification);
- :mod:`.commands` sends COMMAND_LONG (arm, mode, mission start) with COMMAND_ACK retries;
  :mod:`.modes` numbers the flight modes;
- :mod:`.mission_server`, :mod:`.mission_store`, :mod:`.server_rules`: the vehicle side of the
  mission protocol, shared by the simulated vehicle and the replanner's threats link;
- :mod:`.worker` runs a loop with its socket in a thread of its own.

The wire knows missions and messages, not plans: nothing here imports the planner.
"""
