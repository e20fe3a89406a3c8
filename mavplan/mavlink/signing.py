"""MAVLink 2 message signing on mavutil connections, with pymavlink's implementation.

Keys
    A signing key is 32 bytes. :func:`load_key` reads it from a file given by path, else from
    the environment variable ``MAVPLAN_SIGNING_KEY``; no key means no signing. A key file holds
    either 64 hexadecimal digits (surrounding white space, such as a final newline, is ignored)
    or exactly 32 raw bytes; the variable holds 64 hexadecimal digits. An all-zero key is
    refused: MAVLink's SETUP_SIGNING uses it to mean "signing off". Keep key files private
    (``chmod 600``); :func:`load_key` warns when others may read one. Ground stations that
    derive the key from a passphrase (MAVProxy's ``signing setup PASSPHRASE``, Mission Planner)
    use SHA-256 of the passphrase: :func:`key_from_passphrase`, or
    ``python -m mavplan.mavlink.signing`` which reads a passphrase on stdin and prints the hex key.
    Error messages never show a key.

On a connection
    :func:`setup_signing` (``conn.setup_signing`` of mavutil underneath) makes the connection
    sign everything it sends and check everything it receives, and returns the
    :class:`SigningGuard` that counts what it rejected. A received message is accepted when

    * it is signed with the key and its signature timestamp is newer than the last one from
      the same stream (link id, system, component); a stream new to the receiver is accepted
      if its timestamp is at most one minute behind the receiver's signing clock, so a
      recording replayed later is refused; or
    * it is unsigned (MAVLink 1 included) and its message type is in ``allow_unsigned``
      (none by default; RADIO_STATUS from a telemetry radio is the usual candidate).

    Everything else is dropped by pymavlink's parser (the connection returns a BAD_DATA
    message with reason "Invalid signature") and counted by reason: ``unsigned_rejected``,
    ``bad_signature_rejected`` (signed, but not with this key) or ``replay_rejected`` (signed
    with this key, timestamp not newer). pymavlink signs, parses, drops and keeps the signing
    state; the check of an incoming signature is the guard's, installed as the connection's
    ``check_signature``: it verifies the signature *before* looking at the timestamp, as the
    MAVLink signing guide requires, so a forged packet cannot move a stream's timestamp.
    pymavlink's own check records the timestamp first (one forged packet with a far-future
    timestamp then locks the genuine sender out), and before pymavlink PR #1087 (2025) it
    never advanced a stream's timestamp after its first packet, which let replays through.

Set up signing after :func:`mavplan.mavlink.dialect.attach`: both act on ``conn.mav``.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import os
import stat
import sys
import warnings
from collections import deque
from collections.abc import Collection, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

from ..enums import TextEnum
from ..errors import InputError

log = logging.getLogger(__name__)

#: Environment variable holding the signing key as 64 hexadecimal digits.
ENV_VAR = "MAVPLAN_SIGNING_KEY"
#: Length of a MAVLink 2 signing key in bytes.
KEY_LEN = 32
_SIG_LEN = 6
#: A signed stream new to the receiver is refused if its timestamp is this far behind the
#: receiver's signing clock (10 us units: one minute, as the MAVLink signing guide says).
NEW_STREAM_MAX_AGE = 6_000_000


class SigningKeyError(InputError):
    """A signing key that cannot be used (the message never shows the key)."""


# --------------------------------------------------------------------------- keys


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte key MAVProxy and Mission Planner derive from a passphrase: SHA-256 of its UTF-8."""
    if not passphrase:
        raise SigningKeyError("passphrase", None, "must not be empty")
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def _check_key(key: bytes, where: str) -> bytes:
    if len(key) != KEY_LEN:
        raise SigningKeyError(where, None, f"a signing key is {KEY_LEN} bytes, got {len(key)}")
    if not any(key):
        raise SigningKeyError(where, None, "an all-zero key means 'signing off' in MAVLink; use a random key")
    return bytes(key)


def _from_hex(text: str, where: str) -> bytes:
    t = text.strip()
    if len(t) != 2 * KEY_LEN or any(c not in "0123456789abcdefABCDEF" for c in t):
        raise SigningKeyError(where, None, f"must be {2 * KEY_LEN} hexadecimal digits (got {len(t)} characters)")
    return _check_key(bytes.fromhex(t), where)


def parse_key(data: bytes | str, where: str = "signing key") -> bytes:
    """A key from 64 hex digits (text or bytes, white space around ignored) or 32 raw bytes."""
    if isinstance(data, str):
        return _from_hex(data, where)
    stripped = data.strip()
    if len(stripped) == 2 * KEY_LEN and all(c in b"0123456789abcdefABCDEF" for c in stripped):
        return _from_hex(stripped.decode("ascii"), where)
    if len(data) == KEY_LEN:
        return _check_key(data, where)
    raise SigningKeyError(
        where,
        None,
        f"must hold {2 * KEY_LEN} hexadecimal digits or exactly {KEY_LEN} raw bytes (got {len(data)} bytes)",
    )


def load_key(path: str | os.PathLike | None = None, env: Mapping[str, str] | None = None) -> bytes | None:
    """The signing key from the file ``path`` if given, else from ``$MAVPLAN_SIGNING_KEY``;
    None when neither is set (signing off). Raises :class:`SigningKeyError` for a bad key."""
    if path is not None:
        p = Path(path)
        where = f"signing key file {p}"
        try:
            data = p.read_bytes()
            mode = p.stat().st_mode
        except OSError as e:
            raise SigningKeyError(where, None, f"cannot read: {e.strerror or e}") from None
        if os.name == "posix" and mode & (stat.S_IRGRP | stat.S_IROTH):
            warnings.warn(f"{p} can be read by other users; chmod 600 it", stacklevel=2)
        return parse_key(data, where)
    env = os.environ if env is None else env
    value = env.get(ENV_VAR)
    if value is None or value.strip() == "":
        return None
    return _from_hex(value, ENV_VAR)


# --------------------------------------------------------------------------- the guard


@dataclass
class SigningCounters:
    """What a signed connection received, by outcome (message counts)."""

    signed_accepted: int = 0
    unsigned_allowed: int = 0
    unsigned_rejected: int = 0
    bad_signature_rejected: int = 0
    replay_rejected: int = 0

    @property
    def rejected(self) -> int:
        return self.unsigned_rejected + self.bad_signature_rejected + self.replay_rejected

    def as_dict(self) -> dict[str, int]:
        d = asdict(self)
        d["rejected"] = self.rejected
        return d


class SigningVerdict(TextEnum):
    """Why the guard refused a message."""

    UNSIGNED = "unsigned"
    BAD_SIGNATURE = "bad_signature"
    REPLAY = "replay"


@dataclass(frozen=True)
class Rejection:
    """One message the guard refused: ``reason``, a :class:`SigningVerdict`;
    ``src_system``/``src_component`` are None for unsigned messages (pymavlink does not pass
    them to the unsigned check)."""

    reason: SigningVerdict
    msg_id: int
    src_system: int | None
    src_component: int | None


class SigningGuard:
    """The incoming check of one signed connection, and its counters.

    ``counters`` (:class:`SigningCounters`) and ``recent`` (the last ``recent_max``
    :class:`Rejection` s) are for the event log; memory stays bounded however many messages
    are refused. Made by :func:`setup_signing`.
    """

    def __init__(self, key: bytes, allow_unsigned: Collection[int] = (), recent_max: int = 32):
        self._key = _check_key(bytes(key), "signing key")
        self._allow = frozenset(int(i) for i in allow_unsigned)
        self.counters = SigningCounters()
        self.recent: deque[Rejection] = deque(maxlen=recent_max)
        self._signed_failed = False
        self._mav = None

    @property
    def allow_unsigned_ids(self) -> frozenset[int]:
        return self._allow

    def _check_signature(self, msgbuf, src_system: int, src_component: int) -> bool:
        # pymavlink's decode() calls this for every signed packet. The signature is checked
        # first, so a forged packet never moves a stream's timestamp; then the timestamp rules
        # of the MAVLink signing guide, kept in pymavlink's own signing state.
        digest = hashlib.sha256(self._key + bytes(msgbuf[:-_SIG_LEN])).digest()[:_SIG_LEN]
        msg_id = _msg_id(msgbuf)
        if not hmac.compare_digest(digest, bytes(msgbuf[-_SIG_LEN:])):
            return self._signed_failure(SigningVerdict.BAD_SIGNATURE, msg_id, src_system, src_component)
        state = self._mav.signing
        link_id = msgbuf[-13]
        timestamp = int.from_bytes(bytes(msgbuf[-12:-_SIG_LEN]), "little")
        stream = (link_id, src_system, src_component)
        last = state.stream_timestamps.get(stream)
        if last is not None:
            if timestamp <= last:
                return self._signed_failure(SigningVerdict.REPLAY, msg_id, src_system, src_component)
        elif timestamp + NEW_STREAM_MAX_AGE < state.timestamp:
            return self._signed_failure(SigningVerdict.REPLAY, msg_id, src_system, src_component)
        state.stream_timestamps[stream] = timestamp
        state.timestamp = max(state.timestamp, timestamp)
        self.counters.signed_accepted += 1
        return True

    def _signed_failure(self, reason: SigningVerdict, msg_id: int, src_system, src_component) -> bool:
        self._reject(reason, msg_id, src_system, src_component)
        if reason is SigningVerdict.REPLAY:
            self.counters.replay_rejected += 1
        else:
            self.counters.bad_signature_rejected += 1
        self._signed_failed = True
        return False

    def _allow_unsigned(self, mav, msg_id: int) -> bool:
        # pymavlink calls this for unsigned packets and for signed ones that failed the check;
        # the latter stay refused (accepting badly signed packets is not offered).
        if self._signed_failed:
            self._signed_failed = False
            return False
        if msg_id in self._allow:
            self.counters.unsigned_allowed += 1
            return True
        self._reject(SigningVerdict.UNSIGNED, msg_id, None, None)
        self.counters.unsigned_rejected += 1
        return False

    def _reject(self, reason, msg_id, src_system, src_component) -> None:
        log.debug("refused message %d from %s/%s: %s", msg_id, src_system, src_component, reason)
        self.recent.append(Rejection(reason, msg_id, src_system, src_component))

    def install(
        self, conn, sign_outgoing: bool = True, link_id: int | None = None, initial_timestamp: int | None = None
    ):
        """Set up signing on the mavutil connection ``conn`` with this guard; returns ``conn``."""
        mav = conn.mav
        module = sys.modules.get(type(mav).__module__)
        if getattr(module, "WIRE_PROTOCOL_VERSION", None) != "2.0" or conn.WIRE_PROTOCOL_VERSION != "2.0":
            # a MAVLink 1 object cannot sign, and mavutil would replace it (signing state and
            # all) on the first MAVLink 2 byte received
            raise RuntimeError("signing needs a MAVLink 2 connection: mavplan.mavlink.dialect.attach() it first")
        if getattr(mav, "_mavplan_signing_guard", None) is not None:
            raise RuntimeError("signing is already set up on this connection")
        conn.setup_signing(
            self._key,
            sign_outgoing=sign_outgoing,
            allow_unsigned_callback=self._allow_unsigned,
            initial_timestamp=initial_timestamp,
            link_id=link_id,
        )
        self._mav = mav
        mav.check_signature = self._check_signature  # decode() calls self.check_signature(...)
        mav._mavplan_signing_guard = self
        return conn


def _msg_id(msgbuf) -> int:
    if msgbuf[0] == 0xFD and len(msgbuf) >= 10:
        return msgbuf[7] | (msgbuf[8] << 8) | (msgbuf[9] << 16)
    return msgbuf[5] if len(msgbuf) > 5 else -1


def _resolve_ids(conn, allow_unsigned) -> set[int]:
    module = sys.modules.get(type(conn.mav).__module__)
    ids = set()
    for item in allow_unsigned:
        if isinstance(item, str):
            mid = getattr(module, f"MAVLINK_MSG_ID_{item.upper()}", None)
            if mid is None:
                raise InputError("allow_unsigned", item, "is not a message of this connection's dialect")
            ids.add(int(mid))
        else:
            ids.add(int(item))
    return ids


def setup_signing(
    conn,
    key: bytes,
    allow_unsigned: Collection[int | str] = (),
    sign_outgoing: bool = True,
    link_id: int | None = None,
    initial_timestamp: int | None = None,
) -> SigningGuard:
    """Sign what ``conn`` sends and refuse, and count, what it receives unsigned, badly signed
    or replayed. ``allow_unsigned``: message names (``"RADIO_STATUS"``) or ids accepted
    unsigned. ``link_id``: the signature's link id (mavutil picks a new one per connection when
    None). ``initial_timestamp``: signing clock in 10 us units since 2015-01-01 (now when None).
    Returns the connection's :class:`SigningGuard`."""
    guard = SigningGuard(key, _resolve_ids(conn, allow_unsigned))
    guard.install(conn, sign_outgoing=sign_outgoing, link_id=link_id, initial_timestamp=initial_timestamp)
    return guard


def guard_of(conn) -> SigningGuard | None:
    """The :class:`SigningGuard` set up on ``conn``, or None when it does not sign."""
    return getattr(getattr(conn, "mav", None), "_mavplan_signing_guard", None)


def main(argv: list[str] | None = None) -> int:
    """``python -m mavplan.mavlink.signing``: read a passphrase on stdin, print its key in hex."""
    line = sys.stdin.readline().rstrip("\r\n")
    try:
        print(key_from_passphrase(line).hex())
    except SigningKeyError as e:
        print(f"mavplan.mavlink.signing: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
