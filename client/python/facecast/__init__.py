"""facecast: join a Facecast session from Python.

A pure-Python ctypes binding of libfacecast, the Facecast C API (client/include/facecast/facecast.h):
no compiled extension. Weights come as numpy float32 arrays when numpy is installed, as lists
otherwise (or when you ask, use_numpy=False).

    import facecast
    with facecast.Client("viewer.token") as client:
        client.wait_connected()
        for member in client.roster():
            frame = client.sample(member.participant_id)
            if frame:
                print(member.participant_id, frame.weights[facecast.CHANNELS.index("jawOpen")])

How the library is found: facecast/_native.py (FACECAST_LIBRARY, next to the package, the install
prefix, a source checkout's build/, the system loader). Docs: client/README.md, "Use Facecast from
your engine or app".
"""

import ctypes
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

from . import _native

try:
    import numpy as _np
except ImportError:  # numpy is optional
    _np = None

HAVE_NUMPY = _np is not None

_lib, LIBRARY_PATH = _native.load()

OK, EMPTY = 0, 1
ERR_INVALID_ARGUMENT, ERR_TOKEN, ERR_NOT_CONNECTED, ERR_ROLE, ERR_NOT_FOUND = -1, -2, -3, -4, -5
ERR_NETWORK, ERR_BUSY, ERR_OUT_OF_MEMORY, ERR_INTERNAL = -6, -7, -8, -9

FLAG_UPPER_FACE_NO_CONTACT = 1 << 0
FLAG_LOWER_FACE_LOST = 1 << 1
FLAG_HEAD_POSE_LOST = 1 << 2
FLAG_CALIBRATING = 1 << 3
FLAG_SIMULATED = 1 << 4
FLAG_LIPS_NOT_FOUND = 1 << 5

EVENT_KINDS = ("connected", "disconnected", "joined", "left", "timed_out", "denied", "need_token")
STATES = ("connecting", "challenged", "connected", "waiting", "need_token", "closed")
SAMPLE_STATES = ("interpolated", "held", "fading", "neutral")
ROLES = {1: "publish", 2: "subscribe"}
DISCONNECT_REASONS = {1: "client_left", 2: "server_stopping", 3: "timed_out", 4: "replaced"}
DENY_REASONS = {1: "token_expired", 2: "session_full", 3: "server_full"}


class FacecastError(Exception):
    """A libfacecast call failed: .status (negative code), .name ("FACECAST_ERR_TOKEN", ...) and
    the library's message, which says what was wrong and where."""

    def __init__(self, status: int, message: str):
        self.status = status
        self.name = _lib.facecast_status_name(status).decode()
        super().__init__(f"{message} [{self.name}]")


def _check(status: int) -> int:
    if status < 0:
        raise FacecastError(status, _lib.facecast_last_error().decode(errors="replace"))
    return status


def _ints(fn) -> Tuple[int, int, int]:
    a, b, c = ctypes.c_int(), ctypes.c_int(), ctypes.c_int()
    _check(fn(ctypes.byref(a), ctypes.byref(b), ctypes.byref(c)))
    return a.value, b.value, c.value


def version() -> Tuple[int, int, int]:
    """The loaded library's version (major, minor, patch)."""
    return _ints(_lib.facecast_version)


def schema() -> Tuple[int, int, int]:
    """The frame schema: (schema id, schema version, channel count)."""
    return _ints(_lib.facecast_schema)


def now_us() -> int:
    """The library's monotonic clock in microseconds (the clock of capture times)."""
    return _lib.facecast_now_us()


CHANNELS: Tuple[str, ...] = tuple(
    _lib.facecast_channel_name(i).decode() for i in range(schema()[2]))
CHANNEL_INDEX: Dict[str, int] = {name: i for i, name in enumerate(CHANNELS)}


@dataclass
class Frame:
    """A received (sampled) frame. weights: 28 values in CHANNELS order, numpy float32 array or
    list; position (metres) and rotation (w, x, y, z) of the head; state: how it was made
    ("interpolated", "held", "fading", "neutral")."""
    participant_id: int
    sequence: int
    capture_time_us: int
    weights: Any
    position: Tuple[float, float, float]
    rotation: Tuple[float, float, float, float]
    confidence: float
    flags: int
    state: str

    def weight(self, channel: str) -> float:
        return float(self.weights[CHANNEL_INDEX[channel]])

    def as_dict(self) -> Dict[str, float]:
        return {name: float(self.weights[i]) for i, name in enumerate(CHANNELS)}


@dataclass
class Event:
    kind: str  # one of EVENT_KINDS
    participant_id: int
    role: str
    reason: Optional[str] = None       # for "disconnected"
    deny_reason: Optional[str] = None  # for "denied"
    time_us: int = 0


@dataclass
class Member:
    participant_id: int
    role: str


def _event(e: _native.Event) -> Event:
    kind = EVENT_KINDS[e.kind] if 0 <= e.kind < len(EVENT_KINDS) else str(e.kind)
    return Event(kind, e.participant_id, ROLES.get(e.role, str(e.role)),
                 DISCONNECT_REASONS.get(e.reason) if kind == "disconnected" else None,
                 DENY_REASONS.get(e.deny_reason) if kind == "denied" else None, e.time_us)


class Client:
    """One participant's connection to a session.

    token: the path of a token file (str or os.PathLike) or its bytes (448; 384 for an older
    token). Connecting happens in the background; wait_connected() waits for it. Options: server
    ("HOST:PORT" instead of the token's), auto_reconnect, dispatch_hz (> 0: on_event/on_frame
    callbacks run on a library thread at that rate; 0: only when you call dispatch()),
    min_delay_ms/max_delay_ms (the jitter buffer's playout delay bounds), use_numpy (default: when
    numpy is installed).
    """

    def __init__(self, token: Union[str, bytes, os.PathLike], *, server: Optional[str] = None,
                 auto_reconnect: bool = True, dispatch_hz: float = 0.0,
                 min_delay_ms: Optional[float] = None, max_delay_ms: Optional[float] = None,
                 use_numpy: Optional[bool] = None):
        self._handle = None
        self._numpy = HAVE_NUMPY if use_numpy is None else bool(use_numpy)
        if self._numpy and not HAVE_NUMPY:
            raise ValueError("use_numpy=True but numpy is not installed (apt install python3-numpy)")
        self._callbacks: List[Any] = []  # ctypes callback objects: kept alive while registered
        self._frame = _native.Frame()
        options = _native.Options()
        _check(_lib.facecast_options_init(ctypes.byref(options)))
        options.auto_reconnect = 1 if auto_reconnect else 0
        self._server = server.encode() if server else None  # kept alive: the options point at it
        options.server_override = self._server
        options.dispatch_hz = float(dispatch_hz)
        if min_delay_ms is not None:
            options.min_delay_ms = float(min_delay_ms)
        if max_delay_ms is not None:
            options.max_delay_ms = float(max_delay_ms)
        handle = _native.ClientPtr()
        if isinstance(token, (bytes, bytearray)):
            data = bytes(token)
            _check(_lib.facecast_connect_bytes(data, len(data), ctypes.byref(options),
                                               ctypes.byref(handle)))
        else:
            _check(_lib.facecast_connect_file(os.fsencode(token), ctypes.byref(options),
                                              ctypes.byref(handle)))
        self._handle = handle

    # --- lifetime ---
    def close(self) -> None:
        """Says goodbye to the server and frees the connection. Idempotent."""
        if self._handle is not None:
            handle, self._handle = self._handle, None
            _check(_lib.facecast_disconnect(handle))
            self._callbacks.clear()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    def _h(self):
        if self._handle is None:
            raise FacecastError(ERR_INVALID_ARGUMENT, "this facecast.Client is closed")
        return self._handle

    # --- state ---
    def stats(self) -> Dict[str, Any]:
        """The connection's statistics (state, ids, clock, packet and frame counters, drops)."""
        s = _native.Stats()
        _check(_lib.facecast_get_stats(self._h(), ctypes.byref(s)))
        drops = {}
        for i in range(_native.DROP_REASON_SLOTS):
            name = _lib.facecast_drop_reason_name(i)
            if name is not None and s.dropped_by_reason[i]:
                drops[name.decode()] = s.dropped_by_reason[i]
        return {
            "state": STATES[s.state], "participant_id": s.participant_id,
            "role": ROLES.get(s.role, str(s.role)), "clock_valid": bool(s.clock_valid),
            "clock_offset_us": s.clock_offset_us, "clock_rtt_us": s.clock_rtt_us,
            "packets_in": s.packets_in, "packets_out": s.packets_out,
            "frames_sent": s.frames_sent, "frames_received": s.frames_received,
            "dropped": s.dropped, "dropped_by_reason": drops, "connects": s.connects,
            "events_dropped": s.events_dropped,
        }

    @property
    def state(self) -> str:
        return self.stats()["state"]

    def wait_connected(self, timeout: float = 10.0) -> bool:
        """Waits until connected; False after `timeout` seconds."""
        end = time.monotonic() + timeout
        while self.state != "connected":
            if time.monotonic() > end:
                return False
            time.sleep(0.005)
        return True

    def set_token(self, token: Union[str, bytes, os.PathLike]) -> None:
        """Replaces the token (after a "need_token" event) and connects again with it."""
        if isinstance(token, (bytes, bytearray)):
            _check(_lib.facecast_set_token_bytes(self._h(), bytes(token), len(token)))
        else:
            _check(_lib.facecast_set_token_file(self._h(), os.fsencode(token)))

    # --- publishing ---
    def publish(self, weights: Union[Sequence[float], Dict[str, float], Any] = (), *,
                position: Sequence[float] = (0.0, 0.0, 0.0),
                rotation: Sequence[float] = (1.0, 0.0, 0.0, 0.0), confidence: float = 1.0,
                flags: int = 0, time_us: int = 0) -> bool:
        """Sends one frame. weights: 28 values in CHANNELS order (list, tuple, numpy array) or a
        {channel name: value} dict (the others 0). time_us: capture time on now_us(), 0 = now.
        False while not connected; FacecastError for a subscribe token or bad values."""
        f = self._frame
        _lib.facecast_frame_init(ctypes.byref(f))
        if isinstance(weights, dict):
            for name, value in weights.items():
                if name not in CHANNEL_INDEX:
                    raise KeyError(f"{name!r} is not a Facecast channel; the 28 are facecast.CHANNELS")
                f.weights[CHANNEL_INDEX[name]] = float(value)
        else:
            n = len(weights)
            if n not in (0, len(CHANNELS)):
                raise ValueError(f"weights: expected {len(CHANNELS)} values (CHANNELS order), "
                                 f"got {n}")
            if n:
                if self._numpy and isinstance(weights, _np.ndarray):
                    ctypes.memmove(f.weights, _np.ascontiguousarray(weights, _np.float32).ctypes.data,
                                   4 * len(CHANNELS))
                else:
                    for i, value in enumerate(weights):
                        f.weights[i] = float(value)
        for i in range(3):
            f.position_m[i] = float(position[i])
        for i in range(4):
            f.rotation_wxyz[i] = float(rotation[i])
        f.confidence = float(confidence)
        f.flags = int(flags)
        f.capture_time_us = int(time_us)
        status = _lib.facecast_publish(self._h(), ctypes.byref(f))
        if status == ERR_NOT_CONNECTED:
            return False
        _check(status)
        return True

    # --- receiving ---
    def poll_event(self) -> Optional[Event]:
        """The oldest pending event, or None."""
        e = _native.Event()
        if _check(_lib.facecast_poll_event(self._h(), ctypes.byref(e))) == EMPTY:
            return None
        return _event(e)

    def events(self) -> List[Event]:
        """Every pending event, oldest first."""
        out = []
        while (e := self.poll_event()) is not None:
            out.append(e)
        return out

    def roster(self) -> List[Member]:
        """The other members now (never yourself)."""
        count = ctypes.c_size_t(0)
        while True:
            capacity = count.value + 8
            members = (_native.Member * capacity)()
            _check(_lib.facecast_roster(self._h(), members, capacity, ctypes.byref(count)))
            if count.value <= capacity:
                return [Member(m.participant_id, ROLES.get(m.role, str(m.role)))
                        for m in members[:count.value]]

    def _convert(self, f: _native.Frame, state: int) -> Frame:
        if self._numpy:
            weights = _np.ctypeslib.as_array(f.weights).astype(_np.float32, copy=True)
        else:
            weights = list(f.weights)
        return Frame(f.participant_id, f.sequence, f.capture_time_us, weights,
                     tuple(f.position_m), tuple(f.rotation_wxyz), f.confidence, f.flags,
                     SAMPLE_STATES[state] if 0 <= state < len(SAMPLE_STATES) else str(state))

    def sample(self, participant_id: int, at_us: Optional[int] = None) -> Optional[Frame]:
        """participant_id's frame to show now (or at at_us, now_us() clock): interpolated, held,
        or fading to neutral. None when that participant is not in the roster or sent nothing."""
        f = _native.Frame()
        state = ctypes.c_int(0)
        status = _lib.facecast_sample(self._h(), participant_id,
                                      now_us() if at_us is None else int(at_us), ctypes.byref(f),
                                      ctypes.byref(state))
        if status == ERR_NOT_FOUND:
            return None
        _check(status)
        return self._convert(f, state.value)

    def member_stats(self, participant_id: int) -> Optional[Dict[str, float]]:
        """How participant_id's frames arrive (received, buffer delay, jitter, loss); None when
        not in the roster."""
        s = _native.MemberStats()
        status = _lib.facecast_get_member_stats(self._h(), participant_id, ctypes.byref(s))
        if status == ERR_NOT_FOUND:
            return None
        _check(status)
        return {"frames_received": s.frames_received, "last_arrival_us": s.last_arrival_us,
                "buffer_delay_ms": s.buffer_delay_ms, "jitter_ms": s.jitter_ms, "loss": s.loss}

    # --- callbacks ---
    def on_event(self, fn: Optional[Callable[[Event], None]]) -> None:
        """Calls fn(event) for every event from dispatch() (or the dispatch thread). None: stop."""
        if fn is None:
            _check(_lib.facecast_set_event_callback(self._h(), _native.EventCallback(), None))
            return
        cb = _native.EventCallback(lambda user, e: fn(_event(e.contents)))
        _check(_lib.facecast_set_event_callback(self._h(), cb, None))
        self._callbacks.append(cb)

    def on_frame(self, fn: Optional[Callable[[Frame], None]]) -> None:
        """Calls fn(frame) for every member's sampled frame on each dispatch(). None: stop."""
        if fn is None:
            _check(_lib.facecast_set_frame_callback(self._h(), _native.FrameCallback(), None))
            return
        cb = _native.FrameCallback(lambda user, f, state: fn(self._convert(f.contents, state)))
        _check(_lib.facecast_set_frame_callback(self._h(), cb, None))
        self._callbacks.append(cb)

    def dispatch(self) -> int:
        """Runs the registered callbacks now, on this thread; returns how many calls it made."""
        calls = ctypes.c_size_t(0)
        _check(_lib.facecast_dispatch(self._h(), ctypes.byref(calls)))
        return calls.value


__all__ = [
    "CHANNELS", "CHANNEL_INDEX", "Client", "Event", "FacecastError", "Frame", "HAVE_NUMPY",
    "LIBRARY_PATH", "Member", "now_us", "schema", "version",
]
