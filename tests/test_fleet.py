"""A fleet on one zenoh network: robotd hub, three simulated robots (processes) connected to it, robotd fleet and
robotd send --all from a monitor. A robot killed with SIGKILL disappears from the view (liveliness DELETE)."""

import json
import signal
import subprocess
import sys
import time

import pytest
import zenoh

from robotd.bus import client_config
from robotd.fleet import FleetView
from tests.conftest import stop_processes, wait_until
from tests.test_daemon import free_port

ROBOTD = [sys.executable, "-m", "robotd"]


def _fleet(hub: str) -> dict[str, dict]:
    r = subprocess.run([*ROBOTD, "fleet", "--connect", hub, "--json", "--wait", "1"], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    return {row["name"]: row for row in json.loads(r.stdout)["robots"]}


@pytest.fixture
def fleet():
    port = free_port()
    hub_ep = f"tcp/127.0.0.1:{port}"
    procs = [subprocess.Popen([*ROBOTD, "hub", "--listen", hub_ep], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)]
    assert "listening" in procs[0].stdout.readline()
    for name in ("r1", "r2", "r3"):
        procs.append(subprocess.Popen(
            [*ROBOTD, "run", "--name", name, "--landmarks", "abstract", "--rate", "10", "--duration", "60",
             "--zenoh-listen", f"tcp/127.0.0.1:{free_port()}", "--zenoh-connect", hub_ep, "--no-status"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
    yield hub_ep, procs
    stop_processes(procs)


def test_hub_fleet_view_a_killed_robot_and_a_fleet_stop(fleet):
    hub, procs = fleet
    assert wait_until(lambda: {n for n, r in _fleet(hub).items() if r["alive"] and r["mode"]} == {"r1", "r2", "r3"},
                      timeout=30)
    rows = _fleet(hub)
    assert all(r["place_cells"] >= 1 and r["base_ok"] and r["state_age_s"] < 2.0 for r in rows.values())
    with zenoh.open(client_config([hub])) as session:  # a view that is watching when r2 dies
        view = FleetView(session)
        assert wait_until(lambda: {r["name"] for r in view.robots() if r["alive"]} == {"r1", "r2", "r3"}, timeout=5)
        procs[2].send_signal(signal.SIGKILL)  # r2: no goodbye
        procs[2].wait(5)
        killed = time.monotonic()
        assert wait_until(lambda: not {r["name"]: r for r in view.robots()}["r2"]["alive"], timeout=5)
        assert time.monotonic() - killed < 2.0  # the liveliness DELETE, when the hub sees the link drop
        view.close()
    later = _fleet(hub)  # a view started afterwards never sees r2 (its token is gone)
    assert "r2" not in later and later["r1"]["alive"] and later["r3"]["alive"]
    r = subprocess.run([*ROBOTD, "send", "--all", "--connect", hub, '{"mode": "stop"}'], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    answers = [json.loads(line) for line in r.stdout.splitlines()]
    assert {a["robot"] for a in answers} == {"r1", "r3"} and all(a["ok"] for a in answers)
    assert wait_until(lambda: {r["mode"] for n, r in _fleet(hub).items() if r["alive"]} == {"stop"}, timeout=10)


def test_the_view_ignores_what_is_not_a_robot_state():
    """Another program (or another version) on robot/*/state: a non-object, bytes that are no JSON, fields of
    other types. The view keeps what it can and the screen still draws."""
    from robotd.bus import zenoh_config
    from robotd.config import ZenohConfig
    from robotd.fleet import format_fleet

    ep = f"tcp/127.0.0.1:{free_port()}"
    with zenoh.open(zenoh_config(ZenohConfig(listen=(ep,)))) as a, zenoh.open(client_config([ep])) as b:
        view = FleetView(b)
        pub = a.declare_publisher("robot/x/state")
        good = a.declare_publisher("robot/y/state")

        def sent() -> bool:
            for payload in (b"[1, 2]", b"\xff\xfe", b'{"mode": 3, "place_cells": "many", "base": [1]}'):
                pub.put(payload)
            good.put(json.dumps({"mode": "explore", "place_cells": 5, "transitions": 9}))
            return {r["name"] for r in view.robots()} == {"x", "y"}

        assert wait_until(sent, timeout=10)
        rows = {r["name"]: r for r in view.robots()}
        assert rows["y"]["place_cells"] == 5 and rows["y"]["mode"] == "explore"
        assert rows["x"]["place_cells"] == "many" and rows["x"]["base_ok"] is None
        assert "many" in format_fleet(view.robots())
        view.close()
