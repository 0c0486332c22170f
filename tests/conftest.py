import os

# numpy as the robotd command runs it (robotd/cli.py): one BLAS thread, set before numpy is first imported
# (OpenBLAS's float32 products round differently on other thread counts: measured on random matrices; an
# 8,000-cycle vision run came out the same either way, but a test process should not depend on the cores)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import time  # noqa: E402

import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

from sim_backend.body import WorldBody  # noqa: E402
from sim_backend.firmware import Faults, KTeamFirmware, PtyFirmware  # noqa: E402

# The machines are shared and noisy (the brief: no timed assertions in tests). Hypothesis's own timing checks are
# such assertions: a 1.08 s pause while drawing one reply failed test_every_reply_round_trips_in_any_chunking
# (FailedHealthCheck too_slow) with nothing wrong in the codec. What is checked stays: every example drawn.
settings.register_profile("shared-machine", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("shared-machine")


class ManualClock:
    """A clock the test advances: the emulated body moves only when told to."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t

    def advance(self, dt: float) -> None:
        self.t += dt


def stop_processes(procs, timeout: float = 10.0) -> None:
    """SIGTERM every process still running, then wait for each (SIGKILL after ``timeout``)."""
    import signal
    import subprocess

    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()


def model_file_without(path, prefix: str, out):
    """A copy of the model file ``path`` at ``out`` without its ``prefix`` arrays (``"poses/"``): the file an
    older robotd, which had no such stage, wrote. Returns the copy's header and arrays, for tests to vary."""
    import json

    import numpy as np

    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if not k.startswith(prefix)}
    header = json.loads(bytes(arrays.pop("header")).decode())
    header["arrays"] = [a for a in header["arrays"] if not a.startswith(prefix)]
    np.savez(out, header=np.frombuffer(json.dumps(header).encode(), np.uint8), **arrays)
    return header, arrays


def wait_until(predicate, timeout: float = 10.0, interval: float = 0.01):
    """Poll a condition (not a timing assertion: the timeout only bounds a hang, and is generous because CI
    machines are shared and a daemon in vision mode takes a while to start)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    return predicate()


@pytest.fixture
def clock():
    return ManualClock()


@pytest.fixture
def make_device(tmp_path):
    devices = []

    def make(profile=None, *, clock=None, faults=None, pose=None, room=(3.0, 3.0), link=True, **fw_kw):
        from firmware_protocol.profiles import KOALA

        profile = profile or KOALA
        kw = {"clock": clock} if clock else {}
        body = WorldBody.in_rectangle(profile, room, pose)
        fw = KTeamFirmware(profile, body, **kw, **fw_kw)
        path = str(tmp_path / f"tty{len(devices)}") if link else None
        dev = PtyFirmware(fw, link_path=path, faults=faults or Faults()).start()
        devices.append(dev)
        return dev

    yield make
    for d in devices:
        d.stop()
