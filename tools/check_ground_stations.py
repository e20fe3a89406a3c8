"""Check real ground stations against ``mavplan sitl`` on 127.0.0.1: MAVProxy (``wp load``,
``wp list``, ``wp save``) and MAVSDK's MissionRaw plugin (upload and download of the mission,
the geofence and the rally points), for the ArduPilot and the PX4 flavour.

Not part of the test suite. The ground stations live in a venv of their own (they are no
mavplan dependency), by default /tmp/gcs-venv::

    python3 -m venv /tmp/gcs-venv && /tmp/gcs-venv/bin/pip install mavproxy mavsdk
    .venv/bin/python tools/check_ground_stations.py [--gcs-venv /tmp/gcs-venv] [--flavour px4]

Run it with mavplan's own interpreter: it starts ``mavplan sitl`` (this interpreter, as a
subprocess), drives ``mavproxy.py`` (a subprocess, commands on its stdin) and a small MAVSDK
script (the GCS venv's python), and checks with mavplan's client what the vehicle holds and
what the ground station read back. A tool that is not installed is skipped with a message.
Every line of the report says PASS, FAIL or SKIP; exit code 1 when anything failed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mavplan.mavlink.compare import mission_differences  # noqa: E402
from mavplan.mavlink.connection import open_link  # noqa: E402
from mavplan.mavlink.transfer import MissionClient  # noqa: E402
from mavplan.mission.items import FENCE, MISSION, RALLY, Mission, MissionItem  # noqa: E402
from mavplan.mission.layout import to_vehicle  # noqa: E402
from mavplan.missionfiles import read_mission_file  # noqa: E402
from mavplan.sim.testkit import free_udp_port, sample_mission  # noqa: E402

MISSION_FILE = ROOT / "missions" / "paper-30km.waypoints"
HOME = "36.0180226,127.0221869,0"
REPORT: list[tuple[str, str, str]] = []


def report(status: str, name: str, detail: str) -> None:
    REPORT.append((status, name, detail))
    print(f"{status:4}  {name}: {detail}", flush=True)


class Lines:
    """A subprocess's output lines, collected by a thread; :meth:`wait_for` a substring."""

    def __init__(self, proc):
        self.proc, self.lines = proc, []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, needle: str, timeout_s: float, start: int = 0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(needle in line for line in self.lines[start:]):
                return True
            if self.proc.poll() is not None and not self._t.is_alive():
                return any(needle in line for line in self.lines[start:])
            time.sleep(0.05)
        return False


class Sitl:
    """``mavplan sitl`` as a subprocess on a free loopback port; stopped with SIGTERM."""

    def __init__(self, flavour: str):
        self.port = free_udp_port()
        self.flavour = flavour
        env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "mavplan",
                "sitl",
                "--listen",
                f"udpin:127.0.0.1:{self.port}",
                "--flavour",
                flavour,
                "--home",
                HOME,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            cwd=ROOT,
        )
        self.out = Lines(self.proc)
        if not self.out.wait_for("mavplan sitl:", 15):
            self.stop()
            raise RuntimeError("mavplan sitl did not start: " + "\n".join(self.out.lines))

    @property
    def connect(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def client(self):
        link = open_link(self.connect, timeout_s=5)
        return link, MissionClient(link)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


def _diff(a: Mission, b: Mission, ignore_home: bool = False) -> str:
    d = mission_differences(a, b, ignore_home=ignore_home)
    return "equal" if not d else "; ".join(d)


# -- MAVProxy ------------------------------------------------------------------------------
def check_mavproxy(venv: Path, flavour: str) -> None:
    exe = venv / "bin" / "mavproxy.py"
    name = f"MAVProxy [{flavour}]"
    if not exe.exists():
        report("SKIP", name, f"{exe} not found (pip install mavproxy into {venv})")
        return
    sitl = Sitl(flavour)
    work = Path(tempfile.mkdtemp(prefix="mavproxy-"))
    proc = subprocess.Popen(
        [str(exe), f"--master={sitl.connect}", "--nowait"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
        cwd=work,
    )
    out = Lines(proc)
    try:
        if not out.wait_for("online system", 15):
            report("FAIL", name, "MAVProxy did not see the vehicle: " + " | ".join(out.lines[-5:]))
            return
        mf = read_mission_file(MISSION_FILE)
        n = len(mf.mission)
        mark = len(out.lines)
        proc.stdin.write(f"wp load {MISSION_FILE}\n")
        proc.stdin.flush()
        loaded = out.wait_for("MISSION_ACK: TYPE_MISSION: ACCEPTED", 20, mark)
        sent_line = next((ln for ln in out.lines[mark:] if "Sent all" in ln), "no 'Sent all' line")
        link, client = sitl.client()
        try:
            held = client.download(MISSION)
        finally:
            link.close()
        as_is = not mission_differences(mf.mission, held)
        without_home = not mission_differences(to_vehicle(mf.mission, "px4"), held)
        if loaded and (as_is or without_home):
            report(
                "PASS",
                f"{name} wp load",
                f"{sent_line.strip()}, ACCEPTED; the vehicle holds the "
                f"{n} file items {'as they are' if as_is else 'without the home item'}",
            )
        else:
            report(
                "FAIL",
                f"{name} wp load",
                f"ack={'ACCEPTED' if loaded else 'none'}; vehicle holds {len(held)} items: {_diff(mf.mission, held)}",
            )
        mark = len(out.lines)
        saved = work / "listed.waypoints"
        proc.stdin.write("wp list\n")
        proc.stdin.flush()
        listed = out.wait_for("Saved", 15, mark)
        time.sleep(0.5)
        proc.stdin.write(f"wp save {saved}\n")
        proc.stdin.flush()
        out.wait_for(f"to {saved}", 10, mark)
        if listed and saved.exists():
            got = read_mission_file(saved).mission
            want = held
            ok = len(got) == len(want) and all(
                g.command == w.command
                and g.frame == w.frame
                and abs(g.x - w.x) <= 10
                and abs(g.y - w.y) <= 10
                and abs(g.z - w.z) < 1e-3
                for g, w in zip(got.items, want.items)
            )
            report(
                "PASS" if ok else "FAIL",
                f"{name} wp list + wp save",
                f"MAVProxy read {len(got)} items back; commands, frames and positions "
                f"{'match' if ok else 'differ from'} what the vehicle holds (its file keeps 6 decimals)",
            )
        else:
            report("FAIL", f"{name} wp list", "no list or no saved file: " + " | ".join(out.lines[mark:][-5:]))
    finally:
        try:
            proc.stdin.close()
        except OSError:
            pass
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        rc = sitl.stop()
        if rc != 0:
            report("FAIL", f"mavplan sitl [{flavour}]", f"exit code {rc} after SIGTERM")


# -- MAVSDK --------------------------------------------------------------------------------
SDK_SCRIPT = r"""
import json, sys
from mavsdk import Configuration, Mavsdk
from mavsdk.component_type import ComponentType
from mavsdk.plugins.mission_raw.mission_raw import MissionItem, MissionRaw
FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3",
          "param4", "x", "y", "z", "mission_type")
url, job = sys.argv[1], json.load(open(sys.argv[2]))
sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
out = {}
try:
    sdk.add_any_connection(url)
    system = sdk.first_autopilot(timeout_s=10.0)
    if system is None:
        raise SystemExit("MAVSDK discovered no autopilot")
    mr = MissionRaw(system)
    def items(lst):
        return [MissionItem(**{k: it[k] for k in FIELDS}) for it in lst]
    def dump(lst):
        return [{k: getattr(it, k) for k in FIELDS} for it in lst]
    for step, arg in job:
        try:
            if step == "upload_mission": mr.upload_mission(items(arg)); out[step] = "ok"
            elif step == "upload_geofence": mr.upload_geofence(items(arg)); out[step] = "ok"
            elif step == "upload_rally_points": mr.upload_rally_points(items(arg)); out[step] = "ok"
            elif step == "download_mission": out[step] = dump(mr.download_mission())
            elif step == "download_geofence": out[step] = dump(mr.download_geofence())
            elif step == "download_rallypoints": out[step] = dump(mr.download_rallypoints())
            elif step == "clear_mission": mr.clear_mission(); out[step] = "ok"
        except Exception as e:
            out[step] = "error: " + str(e)
finally:
    sdk.destroy()
print("RESULT " + json.dumps(out))
"""


def _items_json(m: Mission) -> list[dict]:
    return [dataclasses.asdict(it) for it in m.items]


def _mission_of(lst, mission_type: int) -> Mission:
    return Mission.renumbered([MissionItem(**{**d, "mission_type": mission_type}) for d in lst], mission_type)


def check_mavsdk(venv: Path, flavour: str) -> None:
    py = venv / "bin" / "python"
    name = f"MAVSDK mission_raw [{flavour}]"
    probe = (
        subprocess.run(
            [str(py), "-c", "import mavsdk; print(getattr(mavsdk, '__version__', '?'))"], capture_output=True, text=True
        )
        if py.exists()
        else None
    )
    if probe is None or probe.returncode != 0:
        report("SKIP", name, f"the mavsdk package is not importable with {py} (pip install mavsdk)")
        return
    sitl = Sitl(flavour)
    work = Path(tempfile.mkdtemp(prefix="mavsdk-"))
    try:
        mf = read_mission_file(MISSION_FILE)
        mission = to_vehicle(mf.mission, flavour)
        fence, rally = sample_mission(4, FENCE), sample_mission(3, RALLY)
        job = [
            ("upload_mission", _items_json(mission)),
            ("download_mission", None),
            ("upload_geofence", _items_json(fence)),
            ("download_geofence", None),
            ("upload_rally_points", _items_json(rally)),
            ("download_rallypoints", None),
        ]
        (work / "job.json").write_text(json.dumps(job))
        script = work / "sdk.py"
        script.write_text(SDK_SCRIPT)
        r = subprocess.run(
            [str(py), str(script), f"udpout://127.0.0.1:{sitl.port}", str(work / "job.json")],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=work,
        )
        line = next((ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")), None)
        if line is None:
            report(
                "FAIL",
                name,
                f"the MAVSDK script failed (exit {r.returncode}): {(r.stderr or r.stdout).strip().splitlines()[-1:]}",
            )
            return
        res = json.loads(line[7:])
        link, client = sitl.client()
        try:
            for kind, mt, sent, up, down in (
                ("mission", MISSION, mission, "upload_mission", "download_mission"),
                ("geofence", FENCE, fence, "upload_geofence", "download_geofence"),
                ("rally points", RALLY, rally, "upload_rally_points", "download_rallypoints"),
            ):
                if res.get(up) != "ok":
                    report("FAIL", f"{name} upload {kind}", str(res.get(up)))
                    continue
                held = client.download(mt)
                vd = _diff(sent, held)
                dl = res.get(down)
                if isinstance(dl, str):
                    report("FAIL", f"{name} download {kind}", dl)
                    continue
                back = _mission_of(dl, mt)
                bd = _diff(sent, back)
                ok = vd == "equal" and bd == "equal"
                report(
                    "PASS" if ok else "FAIL",
                    f"{name} upload + download {kind}",
                    f"{len(sent)} items; the vehicle holds them: {vd}; MAVSDK read back: {bd}",
                )
            # the other way round: mavplan uploads, MAVSDK downloads
            other = to_vehicle(sample_mission(12, offset=50_000), flavour)
            client.upload(other, verify=True)
        finally:
            link.close()
        (work / "job2.json").write_text(json.dumps([("download_mission", None)]))
        r = subprocess.run(
            [str(py), str(script), f"udpout://127.0.0.1:{sitl.port}", str(work / "job2.json")],
            capture_output=True,
            text=True,
            timeout=60,
            cwd=work,
        )
        line = next((ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")), None)
        got = json.loads(line[7:]).get("download_mission") if line else "no result"
        if isinstance(got, list):
            d = _diff(other, _mission_of(got, MISSION))
            report(
                "PASS" if d == "equal" else "FAIL", f"{name} download of a mavplan upload", f"{len(other)} items: {d}"
            )
        else:
            report("FAIL", f"{name} download of a mavplan upload", str(got))
    finally:
        rc = sitl.stop()
        if rc != 0:
            report("FAIL", f"mavplan sitl [{flavour}]", f"exit code {rc} after SIGTERM")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--gcs-venv",
        type=Path,
        default=Path(os.environ.get("MAVPLAN_GCS_VENV", "/tmp/gcs-venv")),
        help="venv holding mavproxy and mavsdk (default /tmp/gcs-venv or $MAVPLAN_GCS_VENV)",
    )
    ap.add_argument(
        "--flavour", choices=("ardupilot", "px4"), action="append", help="flavour(s) to check (default both)"
    )
    ap.add_argument("--only", choices=("mavproxy", "mavsdk"), default=None)
    args = ap.parse_args(argv)
    for flavour in args.flavour or ["ardupilot", "px4"]:
        if args.only in (None, "mavproxy"):
            check_mavproxy(args.gcs_venv, flavour)
        if args.only in (None, "mavsdk"):
            check_mavsdk(args.gcs_venv, flavour)
    failed = sum(s == "FAIL" for s, _, _ in REPORT)
    passed = sum(s == "PASS" for s, _, _ in REPORT)
    skipped = sum(s == "SKIP" for s, _, _ in REPORT)
    print(f"\n{passed} passed, {failed} failed, {skipped} skipped")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
