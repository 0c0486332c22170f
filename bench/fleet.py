"""A fleet through one hub: state delivery rate and latency at the fleet view, and the hub's CPU.

--robots zenoh sessions (peers, gossip on, as the daemon) put a real robotd state message (one a simulated
daemon published, with the send time added) on robot/<name>/state at --hz, connected to a `robotd hub`
process; a monitor session (as `robotd fleet`) subscribes robot/*/state through the hub. The peer, in the
same run: the same robots and monitor with no hub, the monitor connected to every robot directly.
Figures: delivered / sent, latency median and 99th percentile (send -> monitor callback, one clock), the
hub's CPU (its process's user + system time over the run). Peers with gossip on (robotd's defaults) learn each
other's endpoints through the hub and then open direct links, so the hub mostly brokers discovery: its CPU says
so, and the latency is that of the direct links.

    python bench/fleet.py [--robots 10] [--hz 20] [--seconds 10] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import threading
import time
from importlib import metadata

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the robotd command runs numpy (robotd/cli.py)

import numpy as np  # noqa: E402
import zenoh  # noqa: E402
from common import free_port  # noqa: E402

from robotd import config as C  # noqa: E402
from robotd.bus import client_config, zenoh_config  # noqa: E402


def sample_state() -> dict:
    """One state message as the daemon publishes it (a simulated robot, abstract landmarks, 50 cycles)."""
    from robotd.backends import SimBackend
    from robotd.loop import Daemon

    d = Daemon(SimBackend("one-room"), name="bench")
    d.start()
    d.run(max_cycles=50)
    return d.last_state


def cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run(robots: int, hz: float, seconds: float, hub: bool, state: dict) -> dict:
    hub_proc, hub_ep = None, None
    if hub:
        hub_ep = f"tcp/127.0.0.1:{free_port()}"
        hub_proc = subprocess.Popen([sys.executable, "-m", "robotd", "hub", "--listen", hub_ep],
                                    stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        hub_proc.stdout.readline()
    eps = [f"tcp/127.0.0.1:{free_port()}" for _ in range(robots)]
    sessions = [zenoh.open(zenoh_config(C.ZenohConfig(listen=(ep,), connect=(hub_ep,) if hub else ())))
                for ep in eps]
    monitor = zenoh.open(client_config([hub_ep] if hub else eps))
    lat: list[float] = []
    got = [0]
    lock = threading.Lock()

    def on_state(sample) -> None:
        t = time.perf_counter()
        sent = json.loads(sample.payload.to_bytes())["bench_sent"]
        with lock:
            lat.append(t - sent)
            got[0] += 1

    sub = monitor.declare_subscriber("robot/*/state", on_state)
    pubs = [s.declare_publisher(f"robot/r{i}/state") for i, s in enumerate(sessions)]
    time.sleep(1.0)  # routes settle
    cpu0 = cpu_s(hub_proc.pid) if hub_proc else 0.0
    sent, period = 0, 1.0 / hz
    t0 = time.perf_counter()
    nxt = t0
    while time.perf_counter() - t0 < seconds:
        for i, p in enumerate(pubs):
            p.put(json.dumps(state | {"name": f"r{i}", "bench_sent": time.perf_counter()}))
            sent += 1
        nxt += period
        time.sleep(max(0.0, nxt - time.perf_counter()))
    elapsed = time.perf_counter() - t0
    time.sleep(0.5)  # the last samples arrive
    hub_cpu = (cpu_s(hub_proc.pid) - cpu0) / elapsed if hub_proc else None
    sub.undeclare()
    monitor.close()
    for s in sessions:
        s.close()
    if hub_proc:
        hub_proc.terminate()
        hub_proc.wait(10)
    a = np.array(lat) * 1e3
    return {"sent": sent, "delivered": got[0], "delivery": got[0] / max(1, sent),
            "latency_ms_median": float(np.median(a)) if len(a) else None,
            "latency_ms_p99": float(np.percentile(a, 99)) if len(a) else None,
            "hub_cpu_fraction": hub_cpu, "state_bytes": len(json.dumps(state))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--hz", type=float, default=20.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    state = sample_state()
    ours = run(args.robots, args.hz, args.seconds, True, state)
    peer = run(args.robots, args.hz, args.seconds, False, state)
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cpu, Python {platform.python_version()}, "
                      f"eclipse-zenoh {metadata.version('eclipse-zenoh')}",
           "robots": args.robots, "hz": args.hz, "seconds": args.seconds, "hub": ours, "peer_direct": peer,
           "latency_hub_over_direct": (ours["latency_ms_median"] / peer["latency_ms_median"]
                                       if ours["latency_ms_median"] and peer["latency_ms_median"] else None)}
    if args.json:
        print(json.dumps(out))
        return
    print(f"fleet, {out['machine']}: {args.robots} robots x {args.hz:g} Hz state "
          f"({ours['state_bytes']} B) for {args.seconds:g} s")
    for label, r in (("through robotd hub", ours), ("peer: direct, no hub", peer)):
        cpu = f"  hub CPU {100 * r['hub_cpu_fraction']:.1f} % of a core" if r["hub_cpu_fraction"] is not None else ""
        print(f"  {label:<22} delivered {r['delivered']}/{r['sent']} ({100 * r['delivery']:.1f} %)  latency "
              f"median {r['latency_ms_median']:.2f} ms, p99 {r['latency_ms_p99']:.2f} ms{cpu}")
    print(f"  hub/direct latency (medians) {out['latency_hub_over_direct']:.2f}")


if __name__ == "__main__":
    main()
