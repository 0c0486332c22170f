"""Several robots on one zenoh network: a hub to meet at (``robotd hub``) and a view of them all (``robotd fleet``).

The hub is a zenoh session in router mode: robots and monitors connect to it (``[zenoh] connect =
["tcp/hub:7447"]``) and zenoh routes between them. It takes the daemon's own ``[zenoh]`` table, so
``[zenoh.extra]`` (user/password, TLS, access_control) applies to it as to a robot. Robots keep gossip on
(zenoh's default for peers): two peers behind a router with gossip off exchange nothing at all. A lab with
the ``zenohd`` binary should run that instead: it brings the plugins a Python session has not (REST, storage,
the ROS 2 DDS bridge).

The view follows each robot's liveliness token ``robot/<name>`` (with history: the robots already there are
listed at once) and its ``robot/<name>/state``. A robot whose process dies loses its token: zenoh sends a
DELETE when the link drops, and the robot is shown as gone.
"""

from __future__ import annotations

import json
import threading
import time

import zenoh

from .bus import zenoh_config
from .config import ZenohConfig


def hub_config(zc: ZenohConfig) -> zenoh.Config:
    cfg = zenoh_config(zc)
    cfg.insert_json5("mode", '"router"')
    return cfg


class FleetView:
    """Every robot on the network: alive or gone, and what its last state said."""

    def __init__(self, session: zenoh.Session, clock=time.monotonic) -> None:
        self.clock = clock
        self._lock = threading.Lock()
        self._robots: dict[str, dict] = {}
        self._tokens = session.liveliness().declare_subscriber("robot/*", self._on_token, history=True)
        self._states = session.declare_subscriber("robot/*/state", self._on_state)

    def _entry(self, name: str) -> dict:
        return self._robots.setdefault(name, {"alive": False, "since": self.clock(), "state": None, "at": None})

    def _on_token(self, sample) -> None:
        name = str(sample.key_expr).split("/")[1]
        with self._lock:
            e = self._entry(name)
            e["alive"] = sample.kind != zenoh.SampleKind.DELETE
            e["since"] = self.clock()

    def _on_state(self, sample) -> None:
        name = str(sample.key_expr).split("/")[1]
        try:
            st = json.loads(sample.payload.to_bytes())
        except ValueError:
            return
        if not isinstance(st, dict):  # (not a robotd state: another program on the key, or another version)
            return
        with self._lock:
            e = self._entry(name)
            e["state"], e["at"] = st, self.clock()

    def robots(self) -> list[dict]:
        """One row per robot ever seen, by name: alive (its token is there), and from its last state the mode,
        place cells, transitions, base health, loop rate, and the age of that state in seconds."""
        now = self.clock()
        rows = []
        with self._lock:
            for name in sorted(self._robots):
                e = self._robots[name]
                st = e["state"] or {}
                base, loop = (v if isinstance(v, dict) else {} for v in (st.get("base"), st.get("loop")))
                rows.append({
                    "name": name, "alive": e["alive"], "mode": st.get("mode"),
                    "place_cells": st.get("place_cells"), "transitions": st.get("transitions"),
                    "base_ok": base.get("ok"), "rate_hz": loop.get("rate_hz"),
                    "state_age_s": None if e["at"] is None else round(now - e["at"], 3),
                })
        return rows

    def close(self) -> None:
        for s in (self._tokens, self._states):
            try:
                s.undeclare()
            except Exception:
                pass


def format_fleet(rows: list[dict]) -> str:
    head = f"{'robot':<14} {'':<5} {'mode':<9} {'places':>6} {'trans':>6} {'base':<5} {'rate':>6} {'age':>7}"
    lines = [head]
    for r in rows:
        def f(v, fmt: str) -> str:
            if v is None:
                return "-"
            try:
                return format(v, fmt)
            except (TypeError, ValueError):  # a field of another type than robotd publishes: shown as it is
                return str(v)[:9]
        base = "-" if r["base_ok"] is None else "ok" if r["base_ok"] else "LOST"
        lines.append(f"{r['name']:<14} {'' if r['alive'] else 'GONE':<5} {f(r['mode'], ''):<9} "
                     f"{f(r['place_cells'], 'd'):>6} {f(r['transitions'], 'd'):>6} {base:<5} "
                     f"{f(r['rate_hz'], '.1f'):>6} {f(r['state_age_s'], '.1f'):>6}s")
    if len(rows) == 0:
        lines.append("(no robot on this network)")
    return "\n".join(lines)
