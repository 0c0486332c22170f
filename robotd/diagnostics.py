"""Per-component health for the state's ``diagnostics`` block (as kobuki's and create_robot's diagnostics).

Each component gets a level — OK, WARN, ERROR or STALE, the levels of ROS's ``diagnostic_msgs`` — and a
one-line message saying why. The rules read only what the loop already knows (the cycle's faults, the
base's status and link counters, the loop's timing, the recorder, the model saves), so the block costs a
few comparisons a cycle:

- ``base``: ERROR while the base link is lost; WARN when its link counted timeouts, corrupt lines or
  retries within the last ``window`` cycles (the link works, but not cleanly: a loose cable, noise, a
  wrong baud rate); OK otherwise.
- ``compass``: ERROR while lost or not configured; STALE when it answers but its last valid sentence is
  too old; OK otherwise, saying whether the camera has measured its deviation curve (and how large it is).
- ``camera``: in vision mode ERROR while lost or not configured; in abstract mode OK (no camera used).
- ``loop``: WARN while the loop does not hold its rate or this cycle overran its period; OK otherwise.
- ``recording``: ERROR once a recording was stopped by a write failure; OK while recording or off.
- ``storage``: ERROR while the learned map could not be saved (the last attempts failed); OK otherwise.
"""

from __future__ import annotations

import statistics
from collections import deque

from drivers.compass import STALE as COMPASS_STALE

from . import messages as M

_NOISY = ("timeouts", "corrupt", "retries", "firmware_errors")  # link counters that mean "not clean"


class Diagnostics:
    def __init__(self, window: int = 50, turn_window: int = 20) -> None:
        self.window = window  # cycles a link error keeps the base at WARN
        self._history: deque[dict[str, int]] = deque(maxlen=window + 1)
        # the views the place cells turned back, over the last turn_window cycles (one second at 20 Hz): a compass
        # disturbed by steel reads off for as long as the robot is near it, views in a row, while a view turned
        # once in a while at a place field's edge (parallax, an exact compass: 8 in 1,000 cycles of a one-room
        # daemon run, never more than 2 in 20) is no disturbance; the count says which it is
        self._turns: deque[float] = deque(maxlen=turn_window)

    def __call__(self, faults: dict[str, str], base: dict, loop: M.LoopHealth, vision: bool,
                 recording: str | None, recording_error: str | None, save_failures: int,
                 model_path: str, compass_deviation_deg: float | None = None,
                 compass_turned_deg: float | None = None) -> dict[str, M.Diagnostic]:
        """``recording``: the file being recorded (None: not recording); ``recording_error``: why a recording
        stopped, if one did; ``save_failures``: consecutive failed saves of the map; ``compass_deviation_deg``:
        the largest error of the compass's deviation curve taken out (None: none measured, or none over 2°);
        ``compass_turned_deg``: how far the place cells turned this cycle's view back, a compass error beyond their
        tolerance found by the camera (PlaceParams.compass_search_deg; None: not turned); the compass's message
        says how many of the last ``turn_window`` views were, and their median."""
        self._turns.append(abs(compass_turned_deg) if compass_turned_deg else 0.0)
        turned = [t for t in self._turns if t]
        turns = (float(statistics.median(turned)), len(turned), len(self._turns)) if turned else None
        out = {"base": self._base(faults, base), "compass": _compass(faults, compass_deviation_deg, turns)}
        if vision:
            out["camera"] = (M.Diagnostic("ERROR", f"lost: {faults['camera']}") if "camera" in faults
                             else M.Diagnostic("OK", "frames arriving"))
        else:
            out["camera"] = M.Diagnostic("OK", "not used (abstract landmarks)")
        if not loop.rate_held:
            out["loop"] = M.Diagnostic("WARN", f"not holding its rate: {loop.rate_hz:.1f} Hz for "
                                               f"{1.0 / loop.period:.0f} Hz, {loop.overruns} overruns")
        elif loop.lateness > loop.period:
            out["loop"] = M.Diagnostic("WARN", f"this cycle started {1e3 * loop.lateness:.0f} ms late")
        else:
            out["loop"] = M.Diagnostic("OK", f"{loop.rate_hz:.1f} Hz")
        if recording_error is not None:
            out["recording"] = M.Diagnostic("ERROR", f"stopped: {recording_error}")
        else:
            out["recording"] = M.Diagnostic("OK", f"recording to {recording}" if recording else "off")
        if save_failures:
            out["storage"] = M.Diagnostic("ERROR", f"the map could not be saved to {model_path} "
                                                   f"({save_failures} attempts)")
        else:
            out["storage"] = M.Diagnostic("OK", f"map kept in {model_path}" if model_path else "map not kept")
        return out

    def _base(self, faults: dict[str, str], base: dict) -> M.Diagnostic:
        counters = {k: int(base.get("counters", {}).get(k, 0)) for k in _NOISY}
        self._history.append(counters)
        if "base" in faults or not base.get("ok", True):
            return M.Diagnostic("ERROR", f"lost: {faults.get('base') or base.get('reason') or 'not ok'}")
        first = self._history[0]
        grew = {k: counters[k] - first[k] for k in _NOISY if counters[k] > first[k]}
        if grew:
            said = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in grew.items())
            return M.Diagnostic("WARN", f"{said} in the last {len(self._history) - 1} cycles")
        return M.Diagnostic("OK", base.get("firmware") or "ok")


def _compass(faults: dict[str, str], deviation_deg: float | None = None,
             turns: tuple[float, int, int] | None = None) -> M.Diagnostic:
    why = faults.get("compass")
    if why is None:
        text = "headings arriving"
        if deviation_deg is not None:
            text += f"; a deviation of up to {deviation_deg:.1f} deg, measured by the camera, taken out"
        if turns is not None:
            deg, k, n = turns
            text += (f"; {k} of the last {n} views read {deg:.1f} deg off (median) by the camera, beyond the "
                     f"tolerance, and turned back (many in a row: steel nearby?)")
        return M.Diagnostic("OK", text)
    if why.startswith(COMPASS_STALE):
        return M.Diagnostic("STALE", why)
    return M.Diagnostic("ERROR", f"lost: {why}")
