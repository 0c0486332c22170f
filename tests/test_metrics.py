"""The [metrics] endpoint: robotd run serves /metrics, read back with Prometheus's own text parser."""

import subprocess
import sys
import time
import urllib.request

import pytest
from prometheus_client.parser import text_string_to_metric_families

from robotd import config as C
from tests.test_daemon import free_port


def scrape(url: str) -> dict:
    text = urllib.request.urlopen(url, timeout=2).read().decode()
    out = {}
    for fam in text_string_to_metric_families(text):
        for s in fam.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = s.value
    return out


def test_robotd_run_serves_metrics_a_prometheus_parser_reads(tmp_path):
    port = free_port()
    cfg = tmp_path / "robotd.toml"
    cfg.write_text(f'[robot]\nrate_hz = 50.0\n[camera]\nlandmarks = "abstract"\n[zenoh]\nlisten = '
                   f'["tcp/127.0.0.1:{free_port()}"]\n[metrics]\nlisten = "127.0.0.1:{port}"\n')
    proc = subprocess.Popen([sys.executable, "-m", "robotd", "run", "--config", str(cfg), "--duration", "20",
                             "--no-status"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url, seen, deadline = f"http://127.0.0.1:{port}/metrics", {}, time.monotonic() + 15
        while time.monotonic() < deadline:
            try:
                seen = scrape(url)
            except OSError:
                seen = {}
            if seen.get(("robotd_loop_lateness_seconds_count", ()), 0) >= 50:
                break
            time.sleep(0.2)
        assert seen.get(("robotd_loop_lateness_seconds_count", ()), 0) >= 50, proc.stderr
        assert seen[("robotd_place_cells", ())] >= 1 and ("robotd_transitions", ()) in seen
        assert seen[("robotd_base_ok", ())] == 1 and ("robotd_loop_overruns_total", ()) in seen
        assert seen[("robotd_component_level", (("component", "base"),))] == 0  # OK
        assert seen[("robotd_base_commands_total", ())] > 0  # the simulated base's own counter
        # the histogram is cumulative: its +Inf bucket holds every cycle counted
        assert seen[("robotd_loop_lateness_seconds_bucket", (("le", "+Inf"),))] == \
            seen[("robotd_loop_lateness_seconds_count", ())]
    finally:
        proc.terminate()
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert f"metrics on http://127.0.0.1:{port}/metrics" in out


@pytest.mark.parametrize("value", ["9108", "localhost:", "127.0.0.1:99999", "127.0.0.1:x"])
def test_a_bad_metrics_address_names_the_key(value):
    with pytest.raises(C.ConfigError, match=r"\[metrics\] listen = .*host:port"):
        C.from_dict({"metrics": {"listen": value}})


def test_a_taken_metrics_port_fails_at_start_naming_it(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        cfg = tmp_path / "robotd.toml"
        cfg.write_text(f'[zenoh]\nlisten = ["tcp/127.0.0.1:{free_port()}"]\n[metrics]\nlisten = "127.0.0.1:{port}"\n')
        r = subprocess.run([sys.executable, "-m", "robotd", "run", "--config", str(cfg), "--duration", "1",
                            "--no-status"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and f"[metrics] listen = 127.0.0.1:{port}: cannot listen" in r.stderr
