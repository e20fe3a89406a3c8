"""Check that MAVSDK's own QGroundControl-plan importer accepts mavplan's ``.plan`` files.

MAVSDK's ``MissionRaw.import_qgroundcontrol_mission`` is the real importer (C++, inside the
``mavsdk`` wheel), so this runs it on a file and compares what it builds with mavplan's own
reading of the same file, item for item. It needs a MAVSDK system, so a minimal fake
autopilot (HEARTBEAT only, pymavlink, 127.0.0.1) is started for it; MAVSDK inserts the home
item only when the autopilot is ArduPilot, so the check runs once as ArduPilot and once as PX4.

``mavsdk`` is not a mavplan dependency; run this from an environment that has it::

    python -m venv /tmp/mavsdk-venv && /tmp/mavsdk-venv/bin/pip install mavsdk pymavlink numpy scipy pyproj
    PYTHONPATH=. /tmp/mavsdk-venv/bin/python tools/check_mavsdk_import.py missions/paper-400km.plan

Exit code 0 when every file matches, 1 otherwise.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pymavlink import mavutil

from mavplan.mission.builder import drop_home
from mavplan.missionfiles import read_mission_file

PORT = 14599


def _fake_autopilot(autopilot: int, stop: threading.Event) -> None:
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{PORT}", source_system=1, source_component=1)
    try:
        while not stop.is_set():
            conn.mav.heartbeat_send(
                mavutil.mavlink.MAV_TYPE_FIXED_WING, autopilot, 0, 0, mavutil.mavlink.MAV_STATE_STANDBY
            )
            stop.wait(0.2)
    finally:
        conn.close()


def _same(a, b) -> bool:
    fa = (a.seq, a.frame, a.command, a.autocontinue, a.x, a.y, a.mission_type)
    fb = (b.seq, b.frame, b.command, b.autocontinue, b.x, b.y, b.mission_type)
    floats = all(
        (math.isnan(u) and math.isnan(v)) or math.isclose(u, v, rel_tol=1e-6, abs_tol=1e-6)
        for u, v in zip((a.param1, a.param2, a.param3, a.param4, a.z), (b.param1, b.param2, b.param3, b.param4, b.z))
    )
    return fa == fb and floats


def check(plan_path: Path, autopilot: int) -> list[str]:
    from mavsdk import Configuration, Mavsdk
    from mavsdk.component_type import ComponentType
    from mavsdk.plugins.mission_raw.mission_raw import MissionRaw, MissionRawError

    problems = []
    stop = threading.Event()
    hb = threading.Thread(target=_fake_autopilot, args=(autopilot, stop), daemon=True)
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(f"udpin://127.0.0.1:{PORT}")
        hb.start()
        system = sdk.first_autopilot(timeout_s=5.0)
        if system is None:
            return ["no autopilot discovered by MAVSDK"]
        try:
            data = MissionRaw(system).import_qgroundcontrol_mission(str(plan_path))
        except MissionRawError as e:
            print(f"{plan_path}: MAVSDK refused it: {e}")
            return [str(e)]
        mf = read_mission_file(plan_path)
        want = mf.mission if autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA else drop_home(mf.mission)
        got = data.mission_items
        if len(got) != len(want):
            problems.append(f"mission: MAVSDK has {len(got)} items, mavplan {len(want)}")
        for g, w in zip(got, want):
            # MAVSDK's home item is frame GLOBAL_INT, mavplan's GLOBAL; MAVSDK marks item 0 current
            if g.seq == 0 and autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
                if (g.x, g.y) != (w.x, w.y) or not math.isclose(g.z, w.z, abs_tol=1e-3):
                    problems.append(f"home: MAVSDK {g.x},{g.y},{g.z} mavplan {w.x},{w.y},{w.z}")
                continue
            if not _same(g, w):
                problems.append(f"item {g.seq}: MAVSDK {vars(g)} mavplan {w}")
        fence = mf.fence_mission()
        if len(data.geofence_items) != len(fence):
            problems.append(f"fence: MAVSDK has {len(data.geofence_items)} items, mavplan {len(fence)}")
        for g, w in zip(data.geofence_items, fence):
            if (g.command, g.x, g.y) != (w.command, w.x, w.y) or not math.isclose(g.param1, w.param1, rel_tol=1e-6):
                problems.append(f"fence item {g.seq}: MAVSDK {vars(g)} mavplan {w}")
        print(
            f"{plan_path} as {'ArduPilot' if autopilot == 3 else 'PX4'}: MAVSDK imported "
            f"{len(got)} mission items, {len(data.geofence_items)} fence items, {len(data.rally_items)} rally "
            f"items; {'OK' if not problems else f'{len(problems)} differences'}"
        )
    finally:
        stop.set()
        if hb.is_alive():
            hb.join(timeout=2.0)
        sdk.destroy()
        time.sleep(0.2)
    return problems


def main(argv: list[str]) -> int:
    paths = [Path(a) for a in argv] or sorted(Path("missions").glob("*.plan"))
    bad = 0
    for p in paths:
        for ap in (mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavutil.mavlink.MAV_AUTOPILOT_PX4):
            problems = check(p, ap)
            for msg in problems[:10]:
                print("  " + msg)
            bad += bool(problems)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
