"""Camera driver: OpenCV ``VideoCapture`` by index, path or URL, captured in its own thread.

The loop never waits for the camera: it takes :meth:`Camera.latest`, a frame
with its capture time (monotonic) and sequence number. Faults are states, not
exceptions: ``missing`` (cannot open; retried with back-off), ``stalled`` (no
frame for ``stale_s``), ``frozen`` (the device delivers the same image for
``frozen_after_s``, as a hung USB camera does), ``ended`` (a file source ran
out and is not looped). The daemon pauses place recognition while the camera
is not ``ok`` and keeps avoiding obstacles.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field

import cv2
import numpy as np


@dataclass(frozen=True)
class Frame:
    image: np.ndarray
    t: float  # monotonic time read() returned it
    seq: int
    wall_time: float


@dataclass(frozen=True)
class CameraStatus:
    ok: bool
    state: str  # ok | starting | missing | stalled | frozen | ended | closed
    reason: str = ""
    counters: dict[str, int] = field(default_factory=dict)


def parse_source(source: int | str) -> int | str:
    """A device index ("0" or 0), a path, or a URL (rtsp://, http://...)."""
    if isinstance(source, int):
        return source
    s = str(source).strip()
    if not s:
        raise ValueError("camera source is empty (use an index like 0, a path or a URL)")
    return int(s) if s.isdigit() else s


class Camera:
    def __init__(
        self,
        source: int | str,
        *,
        width: int | None = None,
        height: int | None = None,
        stale_s: float = 1.0,
        frozen_after_s: float = 2.0,
        loop_file: bool = False,
        pace_file: bool = True,
        backoff_min: float = 0.2,
        backoff_max: float = 5.0,
    ) -> None:
        self.source = parse_source(source)
        self.width, self.height = width, height
        self.stale_s, self.frozen_after_s = stale_s, frozen_after_s
        self.loop_file, self.pace_file = loop_file, pace_file
        self.backoff_min, self.backoff_max = backoff_min, backoff_max
        self.is_file = isinstance(self.source, str) and os.path.isfile(self.source)
        self.counters = {"frames": 0, "read_failures": 0, "reopens": 0, "frozen": 0}
        self._latest: Frame | None = None
        self._state = "starting"
        self._reason = ""
        self._same_since: float | None = None
        self._closed = threading.Event()
        self._thread: threading.Thread | None = None
        self._cond = threading.Condition()

    def start(self) -> Camera:
        self._thread = threading.Thread(target=self._run, name="robotd-camera", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._closed.set()
        if self._thread:
            self._thread.join(timeout=3.0)
        self._state = "closed"

    def __enter__(self) -> Camera:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _open(self) -> cv2.VideoCapture | None:
        cap = cv2.VideoCapture(self.source)
        if not cap.isOpened():
            cap.release()
            return None
        if self.width:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
        if self.height:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
        return cap

    def _run(self) -> None:
        backoff = self.backoff_min
        opened_once = False
        while not self._closed.is_set():
            cap = self._open()
            if cap is None:
                self._state, self._reason = "missing", f"cannot open camera {self.source!r}"
                self._closed.wait(backoff)
                backoff = min(backoff * 2, self.backoff_max)
                continue
            if opened_once:
                self.counters["reopens"] += 1
            opened_once = True
            backoff = self.backoff_min
            try:
                self._capture(cap)
            finally:
                cap.release()
            if self._state == "ended":
                return

    def _capture(self, cap: cv2.VideoCapture) -> None:
        fps = cap.get(cv2.CAP_PROP_FPS) if self.is_file else 0.0
        period = 1.0 / fps if (self.pace_file and fps and fps > 0) else 0.0
        next_t = time.monotonic()
        prev_small: np.ndarray | None = None
        while not self._closed.is_set():
            if period:
                delay = next_t - time.monotonic()
                if delay > 0:
                    self._closed.wait(delay)
                next_t = max(next_t + period, time.monotonic() - period)
            ok, image = cap.read()
            now = time.monotonic()
            if not ok or image is None:
                self.counters["read_failures"] += 1
                if self.is_file:
                    if self.loop_file and cap.set(cv2.CAP_PROP_POS_FRAMES, 0):
                        continue
                    self._state, self._reason = "ended", f"end of file {self.source!r}"
                    return
                self._state, self._reason = "stalled", f"camera {self.source!r} returned no frame"
                return  # reopen
            small = image[::8, ::8]  # a cheap fingerprint: a frozen device repeats every pixel
            if prev_small is not None and small.shape == prev_small.shape and np.array_equal(small, prev_small):
                self._same_since = self._same_since or now
            else:
                self._same_since = None
            prev_small = small.copy()
            with self._cond:
                self.counters["frames"] += 1
                self._latest = Frame(image, now, self.counters["frames"], time.time())
                self._cond.notify_all()
            frozen = self._same_since is not None and now - self._same_since >= self.frozen_after_s
            if frozen and self._state != "frozen":
                self.counters["frozen"] += 1
            self._state = "frozen" if frozen else "ok"
            since = self._same_since
            self._reason = f"identical frames for {now - since:.1f} s" if frozen and since is not None else ""

    def latest(self) -> Frame | None:
        return self._latest

    def wait_frame(self, after_seq: int = 0, timeout: float = 1.0) -> Frame | None:
        with self._cond:
            self._cond.wait_for(lambda: self._latest is not None and self._latest.seq > after_seq, timeout)
            f = self._latest
            return f if f is not None and f.seq > after_seq else None

    def status(self) -> CameraStatus:
        state, reason = self._state, self._reason
        latest = self._latest
        if state == "ok" and latest is not None and time.monotonic() - latest.t > self.stale_s:
            state, reason = "stalled", f"no frame for more than {self.stale_s} s"
        return CameraStatus(state == "ok", state, reason, dict(self.counters))
