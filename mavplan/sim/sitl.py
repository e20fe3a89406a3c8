"""The real autopilots as local processes: ArduPilot SITL (ArduCopter, ArduPlane) and PX4 SITL
with its SIH simulator, started at a given home, on loopback ports of their own, and stopped by
their PID, whatever happens.

ArduPilot: ``arducopter`` / ``arduplane`` built for SITL, with ``default_params/copter.parm`` or
``plane.parm`` beside it (as ArduPilot's ``Tools/autotest/default_params``). Started as
``BINARY --model + | plane --speedup X --defaults PARM -I N -w --home LAT,LON,ALT,HDG`` in a
scratch folder; MAVLink on ``tcp:127.0.0.1:5760 + 10 N`` (SERIAL0). Its sockets listen on all
interfaces (ArduPilot SITL has no option for that); mavplan talks to it on 127.0.0.1 only.

PX4: a folder holding ``bin/px4`` and ``etc/`` (the ROMFS), built with ``make px4_sitl``;
started as ``bin/px4 -d -i N -w WORKDIR ETC`` with PX4_SIM_MODEL (``sihsim_quadx``,
``sihsim_airplane``), PX4_SIMULATOR=sihsim, PX4_HOME_LAT/LON/ALT, PX4_SIM_SPEED_FACTOR and
logging off (PX4_PARAM_SDLOG_BACKEND=0: SDLOG_MODE=-1 alone leaves the logger on). MAVLink: PX4
sends to ``127.0.0.1:14540 + N`` (its API link), which mavplan listens on. PX4's startup script
runs its modules through ``bin/px4-<module>`` links to ``px4``; a copy of the folder that lost
them (links flattened into small files holding the text ``px4``) is run from a scratch copy of
``bin`` with the links made again.

Where to find them: ``ARDUPILOT_SITL_DIR`` (a folder with ``arducopter``, ``arduplane`` and
``default_params/``) and ``PX4_SITL_DIR`` (the folder with ``bin/px4``); ``docs/sitl.md`` says
how to build both.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from ..errors import InputError, MavplanError

ARDUPILOT_ENV = "ARDUPILOT_SITL_DIR"
PX4_ENV = "PX4_SITL_DIR"
PX4_MODELS = {"copter": "sihsim_quadx", "plane": "sihsim_airplane"}


class SitlError(MavplanError):
    """A SITL process that would not start or died (exit code 1)."""


def _port_free(port: int) -> bool:
    """Whether ``port`` is free for TCP and UDP on all interfaces (where SITL binds)."""
    for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("", port))
            except OSError:
                return False
    return True


class SitlProcess:
    """A SITL process started in a scratch folder and stopped by its PID (``with`` or
    :meth:`stop`). ``connect_string``: where mavplan reaches it."""

    name = "SITL"

    def __init__(self, workdir: str | Path | None = None):
        self._own_workdir = workdir is None
        self.workdir = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="mavplan-sitl-"))
        self.proc: subprocess.Popen | None = None
        self.connect_string = ""
        self.log_path = self.workdir / "sitl.log"

    def _spawn(self, cmd: list[str], env: dict | None = None) -> None:
        with open(self.log_path, "wb") as log:
            try:
                self.proc = subprocess.Popen(cmd, cwd=self.workdir, stdout=log, stderr=subprocess.STDOUT,
                                             env=env, start_new_session=True)  # fmt: skip
            except OSError as e:
                raise SitlError(f"cannot start {cmd[0]}: {e.strerror or e}") from None

    def log_tail(self, n: int = 12) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return ""

    def check_alive(self) -> None:
        if self.proc is not None and self.proc.poll() is not None:
            raise SitlError(f"{self.name} exited with code {self.proc.returncode}; its output ends:\n{self.log_tail()}")

    def stop(self, timeout_s: float = 10.0) -> None:
        """SIGTERM, then SIGKILL after ``timeout_s``; the scratch folder is removed if it was ours."""
        p = self.proc
        if p is not None and p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(timeout_s)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.proc = None
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self):  # pragma: no cover - subclasses
        raise NotImplementedError


class ArduPilotSitl(SitlProcess):
    """ArduPilot SITL: ``binary`` (``.../arducopter`` or ``.../arduplane``) at ``home`` =
    (lat_deg, lon_deg, alt_m AMSL, heading_deg), ``speedup`` times real time. ``instance``: the
    SITL instance (ports 5760 + 10 N); None picks a free one."""

    def __init__(self, binary: str | Path, *, home, speedup: float = 1.0, instance: int | None = None,
                 defaults: str | Path | None = None, workdir=None):  # fmt: skip
        b = Path(binary)
        if not b.is_file() or not os.access(b, os.X_OK):
            raise InputError("--ardupilot-sitl", str(binary), "is not an executable file (arducopter or arduplane)")
        self.kind = "plane" if "plane" in b.name.lower() else "copter"
        self.name = f"ArduPilot SITL ({b.name})"
        parm = Path(defaults) if defaults is not None else b.parent / "default_params" / f"{self.kind}.parm"
        if not parm.is_file():
            raise InputError("--ardupilot-sitl", str(binary), f"needs its default parameters at {parm}")
        super().__init__(workdir)
        self.binary, self.defaults = b.resolve(), parm.resolve()
        self.home, self.speedup, self.instance = tuple(float(v) for v in home), float(speedup), instance

    def start(self) -> ArduPilotSitl:
        n = self.instance
        if n is None:
            n = next((i for i in range(1, 60) if all(_port_free(5760 + 10 * i + k) for k in (0, 2, 3))), None)
            if n is None:
                raise SitlError("no free SITL instance: ports 5770-6360 are taken")
        self.instance = n
        lat, lon, alt, hdg = self.home
        model = "plane" if self.kind == "plane" else "+"
        cmd = [str(self.binary), "--model", model, "--speedup", f"{self.speedup:g}", "--defaults", str(self.defaults),
               "-I", str(n), "-w", "--home", f"{lat:.7f},{lon:.7f},{alt:.2f},{hdg:g}"]  # fmt: skip
        self._spawn(cmd)
        port = 5760 + 10 * n
        deadline = time.monotonic() + 30.0
        while True:  # SITL listens on SERIAL0 once it has started; it waits there for us
            self.check_alive()
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    self.stop()
                    raise SitlError(f"{self.name} did not open tcp port {port} within 30 s") from None
                time.sleep(0.1)
        self.connect_string = f"tcp:127.0.0.1:{port}"
        return self


class Px4Sitl(SitlProcess):
    """PX4 SITL with SIH: ``folder`` holds ``bin/px4`` and ``etc/``; ``model`` is a SIH airframe
    (``sihsim_quadx``, ``sihsim_airplane``, ...) at ``home`` = (lat_deg, lon_deg, alt_m AMSL),
    ``speed`` times real time (PX4 reaches about 9x-14x here). ``instance``: PX4's -i (API port
    14540 + N); None picks a free one."""

    def __init__(self, folder: str | Path, *, home, model: str = "sihsim_quadx", speed: float = 1.0,
                 instance: int | None = None, workdir=None):  # fmt: skip
        f = Path(folder)
        if not (f / "bin" / "px4").is_file() or not (f / "etc").is_dir():
            raise InputError("--px4-sitl", str(folder), "must be a folder with bin/px4 and etc/ (PX4 SITL)")
        super().__init__(workdir)
        self.folder = f.resolve()
        self.name = f"PX4 SITL ({model})"
        self.model, self.home, self.speed, self.instance = model, tuple(float(v) for v in home), float(speed), instance

    def _bin(self) -> Path:
        """``bin/px4``, from a scratch copy of ``bin`` with its module links made again when they
        were flattened into files."""
        src = self.folder / "bin"
        aliases = [p for p in src.iterdir() if p.name.startswith("px4-") and not p.name.endswith(".sh")]
        if all(p.is_symlink() for p in aliases):
            return src / "px4"
        dst = self.workdir / "bin"
        dst.mkdir(exist_ok=True)
        shutil.copy2(src / "px4", dst / "px4")
        for p in src.iterdir():
            if p.name.endswith(".sh"):
                shutil.copy2(p, dst / p.name)
            elif p.name.startswith("px4-"):
                (dst / p.name).symlink_to("px4")
        return dst / "px4"

    def start(self) -> Px4Sitl:
        n = self.instance
        if n is None:
            n = next((i for i in range(0, 40) if _port_free(14540 + i) and _port_free(14580 + i)
                      and _port_free(18570 + i)), None)  # fmt: skip
            if n is None:
                raise SitlError("no free PX4 instance: ports 14540-14579 are taken")
        self.instance = n
        lat, lon, alt = self.home[:3]
        env = dict(os.environ, PX4_SIM_MODEL=self.model, PX4_SIMULATOR="sihsim", PX4_HOME_LAT=f"{lat:.7f}",
                   PX4_HOME_LON=f"{lon:.7f}", PX4_HOME_ALT=f"{alt:.2f}", PX4_PARAM_SDLOG_MODE="-1",
                   PX4_PARAM_SDLOG_BACKEND="0")  # fmt: skip
        if self.speed != 1.0:
            env["PX4_SIM_SPEED_FACTOR"] = f"{self.speed:g}"
        run = self.workdir / "run"
        run.mkdir(exist_ok=True)
        self._spawn([str(self._bin()), "-d", "-i", str(n), "-w", str(run), str(self.folder / "etc")], env)
        time.sleep(0.2)
        self.check_alive()
        self.connect_string = f"udpin:127.0.0.1:{14540 + n}"
        return self


def find_sitl(env_var: str, *names: str) -> Path | None:
    """The path ``$env_var/<first of names that exists>``, or None when the variable is unset."""
    base = os.environ.get(env_var)
    if not base:
        return None
    for n in names:
        if (Path(base) / n).exists():
            return Path(base) / n
    return Path(base) / names[0]
