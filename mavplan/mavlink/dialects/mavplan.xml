<?xml version="1.0"?>
<!--
  mavplan MAVLink dialect: common.xml plus the THREAT message.

  mavplan.dialect turns it into Python with pymavlink's mavgen on first use
  and caches the result (python -m mavplan.dialect prints where). common.xml
  is taken from the installed pymavlink (pymavlink/dialects/v20/common.xml).

  Message id: 25000. mavplan reserves 25000 - 25099 for its messages.
  - MAVLink 2 only: ids above 255 do not fit MAVLink 1's 8-bit id field,
    and MAVLink 2 is needed for signing anyway.
  - Outside every range allocated in all.xml (common 300-10000, uAvionix
    10001-10999, ardupilotmega 11000-11999, OpenDroneID 12900-12920,
    17000-17158, icarous 42000-42999, cubepilot/Herelink 50000-50099,
    csAirLink 52000-52099, storm32 60000-60049, AVSSUAS 60050-60099) and
    far from where new ranges are handed out (upward from 52100), as the
    MAVLink guide asks of private dialects. A test checks that pymavlink's
    "all" dialect does not use it.
-->
<mavlink>
  <include>common.xml</include>
  <enums>
    <enum name="MAVPLAN_THREAT_ACTION">
      <description>What a THREAT message does to the receiver's threat set.</description>
      <entry value="1" name="MAVPLAN_THREAT_ACTION_ADD">
        <description>Add the threat threat_id at lat/lon with sigma and pk_max; a threat of that id already known is replaced.</description>
      </entry>
      <entry value="2" name="MAVPLAN_THREAT_ACTION_UPDATE">
        <description>Set the position, sigma and pk_max of threat threat_id; a threat not yet known is added (its ADD may have been lost).</description>
      </entry>
      <entry value="3" name="MAVPLAN_THREAT_ACTION_REMOVE">
        <description>Remove threat threat_id; lat, lon, sigma and pk_max are ignored.</description>
      </entry>
      <entry value="4" name="MAVPLAN_THREAT_ACTION_CLEAR_ALL">
        <description>Remove every threat, the scenario's included; all other fields but time_usec are ignored.</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="25000" name="THREAT">
      <description>A threat site for survivability planning: kill probability pk_max * exp(-d^2 / (2 sigma^2)) at ground distance d from (lat, lon). Sent to a mavplan planner by a ground station or another threat source; send it signed (MAVLink 2 signing) where the planner has a key.</description>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (UNIX Epoch time or time since the sender's boot; 0: none). Orders the messages of one sender about one threat: a message older than the last one applied for that threat id (or than the sender's last CLEAR_ALL) is dropped as stale.</field>
      <field type="uint8_t" name="target_system">System ID of the planner (0: all).</field>
      <field type="uint8_t" name="target_component">Component ID of the planner (0: all).</field>
      <field type="uint32_t" name="threat_id">Threat id, chosen by the sender; ignored for CLEAR_ALL.</field>
      <field type="uint8_t" name="action" enum="MAVPLAN_THREAT_ACTION">What to do with the threat.</field>
      <field type="int32_t" name="lat" units="degE7">Latitude of the threat site (WGS84).</field>
      <field type="int32_t" name="lon" units="degE7">Longitude of the threat site (WGS84).</field>
      <field type="float" name="sigma" units="m">Size of the threat: the standard deviation of its Gaussian kill-probability footprint. Greater than 0.</field>
      <field type="float" name="pk_max">Kill probability at the threat site, in (0, 1].</field>
    </message>
  </messages>
</mavlink>
