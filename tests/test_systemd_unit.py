"""The systemd unit: systemd-analyze verify must be silent, the security score low; sd_notify from a real run."""

import os
import re
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from tests.test_daemon import free_port

UNIT_DIR = Path(__file__).resolve().parent.parent / "systemd"
ANALYZE = shutil.which("systemd-analyze")
needs_analyze = pytest.mark.skipif(ANALYZE is None and os.environ.get("CI") != "true",
                                   reason="systemd-analyze not installed (.ci/run installs it)")


def unit_copy(tmp_path: Path) -> Path:
    """The unit with its commands pointing at this environment's robotd (verify checks they exist)."""
    robotd = Path(sys.executable).parent / "robotd"
    assert robotd.exists(), robotd
    text = (UNIT_DIR / "robotd.service").read_text().replace("/usr/local/bin/robotd", str(robotd))
    (tmp_path / "robotd.service").write_text(text)
    shutil.copytree(UNIT_DIR / "robotd.service.d", tmp_path / "robotd.service.d")
    return tmp_path / "robotd.service"


@needs_analyze
def test_unit_verifies_without_any_warning(tmp_path):
    r = subprocess.run([ANALYZE or "systemd-analyze", "verify", "--man=no", str(unit_copy(tmp_path))],
                       capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout == "" and r.stderr == "", r.stdout + r.stderr


@needs_analyze
def test_a_typo_in_the_unit_would_be_caught(tmp_path):
    unit = unit_copy(tmp_path)
    unit.write_text(unit.read_text().replace("DevicePolicy=closed", "DevicePolicy=closed\nDeviceAllw=/dev/null r"))
    r = subprocess.run([ANALYZE or "systemd-analyze", "verify", "--man=no", str(unit)], capture_output=True, text=True)
    assert "DeviceAllw" in r.stderr  # exit code 0 all the same: that is why the test above reads stderr


@needs_analyze
def test_unit_security_exposure_is_low(tmp_path):
    r = subprocess.run([ANALYZE or "systemd-analyze", "security", "--offline=true", str(unit_copy(tmp_path))],
                       capture_output=True, text=True)
    m = re.search(r"Overall exposure level for robotd\.service: ([0-9.]+)", r.stdout + r.stderr)
    assert m, r.stdout + r.stderr
    assert float(m.group(1)) <= 2.0  # (1.8 with mbind allowed back)


def test_unit_declares_what_the_daemon_relies_on():
    text = (UNIT_DIR / "robotd.service").read_text()
    for line in ("Type=notify", "WatchdogSec=", "Restart=on-failure", "ExecStopPost=", "StateDirectory=robotd",
                 "SupplementaryGroups=dialout video", "DevicePolicy=closed", "ProtectSystem=strict",
                 "NoNewPrivileges=yes", "--state-dir /var/lib/robotd", "/etc/robotd/robotd.toml"):
        assert line in text, line


def test_a_run_notifies_ready_watchdog_and_stopping(tmp_path):
    path = str(tmp_path / "notify")
    rx = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    rx.bind(path)
    rx.settimeout(10)
    env = dict(os.environ, PYTHONPATH=os.getcwd(), NOTIFY_SOCKET=path, WATCHDOG_USEC="400000")
    env.pop("WATCHDOG_PID", None)
    proc = subprocess.Popen([sys.executable, "-m", "robotd", "run", "--duration", "1.5", "--no-status",
                             "--zenoh-listen", f"tcp/127.0.0.1:{free_port()}"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    msgs = []
    try:
        while not msgs or msgs[-1] != "STOPPING=1":
            msgs.append(rx.recv(200).decode())
    finally:
        assert proc.wait(10) == 0, proc.stderr.read()
        rx.close()
    assert msgs[0].startswith("READY=1") and "STATUS=" in msgs[0]
    assert msgs.count("WATCHDOG=1") >= 4  # every 0.2 s for 1.5 s while healthy


# -- the unit's syscall filter, for real (issue 10.2) ------------------------------------------------------------


def _group(name: str, cache: dict = {}) -> frozenset:  # noqa: B006 (a cache across calls, on purpose)
    """A syscall name, or a systemd @group expanded (nested groups too) as systemd-analyze lists it."""
    if not name.startswith("@"):
        return frozenset([name.split(":")[0]])
    if name not in cache:
        out = subprocess.run([ANALYZE or "systemd-analyze", "syscall-filter", name], capture_output=True, text=True,
                             check=True).stdout
        names: set[str] = set()
        for line in out.splitlines()[1:]:
            line = line.strip()
            if line and not line.startswith("#"):
                names |= _group(line)
        cache[name] = frozenset(names)
    return cache[name]


def unit_syscalls(text: str) -> set[str]:
    """The syscalls a unit's SystemCallFilter= lines allow, in systemd's order of assignment: the first line
    (without ~) is an allow-list, a later ~ line removes, a later plain line adds back."""
    allowed: set[str] = set()
    lines = re.findall(r"^SystemCallFilter=(.*)$", text, re.M)
    assert lines and not lines[0].startswith("~"), "the unit's filter is an allow-list"
    for line in lines:
        deny = line.startswith("~")
        names = set().union(*(_group(t) for t in line.lstrip("~").split()))
        allowed = allowed - names if deny else allowed | names
    # systemd never filters these (systemd.exec(5)): the process must be able to exec and exit
    return allowed | {"execve", "exit", "exit_group", "getrlimit", "rt_sigreturn", "sigreturn"}


def run_under_filter(allowed: set[str], tmp_path) -> subprocess.CompletedProcess:
    """The installed robotd started as the unit starts it, under a seccomp filter that kills the process on any
    other syscall (systemd's default action), loaded with libseccomp (pyseccomp) before the exec."""
    robotd = Path(sys.executable).parent / "robotd"
    code = (
        "import os, sys, pyseccomp as s\n"
        "f = s.SyscallFilter(s.KILL_PROCESS)\n"
        f"for n in {sorted(allowed)!r}:\n"
        "    try:\n        f.add_rule(s.ALLOW, n)\n"
        "    except Exception:\n        pass  # a name this kernel/arch does not have\n"
        "f.load()\n"
        f"os.execv({str(robotd)!r}, [{str(robotd)!r}, 'run', '--duration', '2', '--no-status', '--state-dir', "
        f"{str(tmp_path)!r}, '--zenoh-listen', 'tcp/127.0.0.1:{free_port()}'])\n")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)


@needs_analyze
def test_the_daemon_starts_and_runs_under_the_units_syscall_filter(tmp_path):
    if os.environ.get("CI") != "true":  # CI installs it (a dev dependency); elsewhere it may be missing
        pytest.importorskip("pyseccomp")
    allowed = unit_syscalls((UNIT_DIR / "robotd.service").read_text())
    r = run_under_filter(allowed, tmp_path)
    assert r.returncode == 0, f"exit {r.returncode} under the unit's filter (-31: SIGSYS, a denied syscall)\n{r.stderr}"
    assert (tmp_path / "model.npz").exists()  # it ran to the end and saved its map
    # the control: the harness does enforce a filter (without mbind, numpy's OpenBLAS is killed at import)
    assert run_under_filter(allowed - {"mbind"}, tmp_path).returncode == -31
