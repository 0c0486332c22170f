"""The daemon's loop at 20 Hz: lateness (p50/p99), overruns and per-stage times, on the simulator and against the
pty firmware (the real driver over a pseudo-terminal), and the state's publish -> remote subscriber latency.

The peer figure for lateness is the schedule itself (a perfect loop has zero); for the publish latency, a
plain zenoh put/get of the same payload between the same two sessions, measured in the same run.

    python bench/loop.py [--seconds 60] [--rate 20] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the robotd command runs numpy (robotd/cli.py)

import numpy as np  # noqa: E402
import zenoh  # noqa: E402
from common import free_port  # noqa: E402

from robotd.backends import HardwareBackend, SimBackend  # noqa: E402
from robotd.bus import Bus, client_config  # noqa: E402
from robotd.config import ZenohConfig  # noqa: E402
from robotd.loop import STAGES, Daemon  # noqa: E402
from sim_backend.firmware import PtyCompass, PtyFirmware  # noqa: E402


def run(backend, seconds: float, rate: float, measure_publish: bool) -> dict:
    port = free_port()
    d = Daemon(backend, name="bench", rate_hz=rate)
    d.bus = Bus("bench", ZenohConfig(listen=(f"tcp/127.0.0.1:{port}",)), map_provider=d.map_json)
    lateness, stages = [], {k: [] for k in STAGES}
    latencies = []
    sent_at: dict[int, float] = {}

    def on_cycle(state: dict) -> None:
        lateness.append(d.stats.lateness_s)
        for k, v in d.stats.stage_ms.items():
            stages[k].append(v)

    publish = d.bus.publish_state

    def timed_publish(state: dict) -> None:  # the clock starts just before the put
        sent_at[state["cycle"]] = time.perf_counter()
        publish(state)

    d.bus.publish_state = timed_publish
    d.on_cycle = on_cycle
    session = zenoh.open(client_config([f"tcp/127.0.0.1:{port}"]))
    if measure_publish:
        def on_state(sample) -> None:
            # the state carries its cycle: latency = receive time - the loop's publish time (same host clock)
            now = time.perf_counter()
            c = json.loads(sample.payload.to_string())["cycle"]
            if c in sent_at:
                latencies.append(now - sent_at[c])

        session.declare_subscriber("robot/bench/state", on_state)
    d.start()
    time.sleep(0.5)
    th = threading.Thread(target=d.run, kwargs={"duration_s": seconds})
    th.start()
    th.join()
    peer = []
    if measure_publish:  # the same payload size through a bare publisher, same sessions
        payload = json.dumps(d.last_state)
        got = threading.Event()
        stamp = [0.0]

        def on_echo(sample) -> None:
            peer.append(time.perf_counter() - stamp[0])
            got.set()

        session.declare_subscriber("robot/bench/peer", on_echo)
        pub = d.bus.session.declare_publisher("robot/bench/peer")
        time.sleep(0.3)
        for _ in range(200):
            got.clear()
            stamp[0] = time.perf_counter()
            pub.put(payload)
            got.wait(1.0)
            time.sleep(1.0 / rate)
    session.close()
    d.bus.close()
    lat = np.array(lateness[5:]) * 1e3
    out = {"cycles": d.stats.cycles, "overruns": d.stats.overruns,
           "lateness_ms_p50": float(np.percentile(lat, 50)), "lateness_ms_p99": float(np.percentile(lat, 99)),
           "stage_ms_median": {k: statistics.median(v) for k, v in stages.items() if v}}
    if measure_publish and latencies:
        lt = np.array(latencies) * 1e3
        out.update(publish_to_subscriber_ms_p50=float(np.percentile(lt, 50)),
                   publish_to_subscriber_ms_p99=float(np.percentile(lt, 99)),
                   peer_bare_put_ms_p50=float(np.percentile(np.array(peer) * 1e3, 50)) if peer else None,
                   state_bytes=len(json.dumps(d.last_state)))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = {"machine": f"{platform.machine()} {os.cpu_count()} cpu, Python {platform.python_version()}",
           "rate_hz": a.rate, "seconds": a.seconds}
    res["sim"] = run(SimBackend("one-room", seed=1), a.seconds, a.rate, measure_publish=True)
    # the daemon's default: rendered camera frames through the vision stage
    res["sim_vision"] = run(SimBackend("one-room", seed=1, vision=True), a.seconds, a.rate, measure_publish=False)
    with tempfile.TemporaryDirectory() as tmp, PtyFirmware(link_path=f"{tmp}/tty") as dev:
        with PtyCompass("hmr3000", heading=dev.firmware.body.compass_heading, link_path=f"{tmp}/cmp") as comp:
            from drivers.compass import Compass

            hw = HardwareBackend("koala", dev.path, compass=Compass(comp.path, "hmr3000"))
            res["pty_firmware"] = run(hw, a.seconds, a.rate, measure_publish=False)
    if a.json:
        print(json.dumps(res))
        return 0
    print(f"loop at {a.rate:g} Hz for {a.seconds:g} s, {res['machine']}")
    for name in ("sim", "sim_vision", "pty_firmware"):
        r = res[name]
        st = "  ".join(f"{k} {v:.2f}" for k, v in r["stage_ms_median"].items())
        print(f"  {name:<13} cycles {r['cycles']:>5}  overruns {r['overruns']:>3}  lateness p50 "
              f"{r['lateness_ms_p50']:.2f} ms  p99 {r['lateness_ms_p99']:.2f} ms   stages (median ms): {st}")
    s = res["sim"]
    if "publish_to_subscriber_ms_p50" in s:
        print(f"  state publish -> remote subscriber: median {s['publish_to_subscriber_ms_p50']:.3f} ms, "
              f"p99 {s['publish_to_subscriber_ms_p99']:.3f} ms ({s['state_bytes']} bytes); "
              f"peer, a bare put of the same payload: median {s['peer_bare_put_ms_p50']:.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
