"""The state's diagnostics block: each rule of robotd/diagnostics.py on the inputs that trigger it."""

from drivers.compass import STALE
from robotd import messages as M
from robotd.diagnostics import Diagnostics


def loop(rate_held=True, lateness=0.001, rate_hz=20.0):
    return M.LoopHealth(0.05, lateness, lateness, 0, {}, rate_hz, rate_held)


def base(ok=True, **counters):
    return {"ok": ok, "reason": "" if ok else "no reply", "firmware": "koala 5.01", "counters": counters}


def run(d, faults=None, b=None, lp=None, vision=False, recording=None, error=None, failures=0, path="/var/x.npz"):
    return d(faults or {}, b or base(), lp or loop(), vision, recording, error, failures, path)


def test_a_clean_robot_is_ok_everywhere():
    out = run(Diagnostics(), recording="/tmp/r.mcap")
    assert {k: v.level for k, v in out.items()} == dict.fromkeys(
        ("base", "compass", "camera", "loop", "recording", "storage"), "OK")
    assert "recording to /tmp/r.mcap" in out["recording"].message and "/var/x.npz" in out["storage"].message


def test_link_errors_warn_for_a_window_then_clear():
    d = Diagnostics(window=10)
    run(d, b=base(timeouts=0, corrupt=0))
    out = run(d, b=base(timeouts=2, corrupt=1))
    assert out["base"].level == "WARN" and "2 timeouts" in out["base"].message and "1 corrupt" in out["base"].message
    for _ in range(9):
        assert run(d, b=base(timeouts=2, corrupt=1))["base"].level == "WARN"
    assert run(d, b=base(timeouts=2, corrupt=1))["base"].level == "OK"  # nothing new for 10 cycles


def test_faults_are_errors_and_a_silent_compass_is_stale():
    out = run(Diagnostics(), faults={"base": "link lost: no reply", "camera": "unplugged",
                                     "compass": f"{STALE} 1.0 s"},
              b=base(ok=False), vision=True)
    assert out["base"].level == "ERROR" and "link lost" in out["base"].message
    assert out["camera"].level == "ERROR" and out["compass"].level == "STALE"
    assert run(Diagnostics(), faults={"compass": "port closed"})["compass"].level == "ERROR"
    assert run(Diagnostics(), faults={"camera": "unplugged"})["camera"].level == "OK"  # abstract mode: not used


def test_the_compass_says_when_its_deviation_is_measured_and_taken_out():
    d = Diagnostics()
    plain = d({}, base(), loop(), False, None, None, 0, "/var/x.npz")["compass"]
    measured = d({}, base(), loop(), False, None, None, 0, "/var/x.npz", compass_deviation_deg=10.4)["compass"]
    assert plain.level == measured.level == "OK" and "deviation" not in plain.message
    assert "10.4 deg" in measured.message and "taken out" in measured.message
    lost = d({"compass": "port closed"}, base(), loop(), False, None, None, 0, "/var/x.npz",
             compass_deviation_deg=10.4)["compass"]
    assert lost.level == "ERROR" and "deviation" not in lost.message  # lost is lost, calibrated or not


def test_the_compass_says_how_many_of_the_last_views_the_camera_turned_back():
    d = Diagnostics(turn_window=4)
    plain = d({}, base(), loop(), True, None, None, 0, "/var/x.npz")["compass"]
    assert plain.level == "OK" and "turned" not in plain.message
    turned = d({}, base(), loop(), True, None, None, 0, "/var/x.npz", compass_turned_deg=-23.4)["compass"]
    assert turned.level == "OK" and "1 of the last 2 views read 23.4 deg off" in turned.message
    for deg in (20.0, 30.0, 25.0):  # a window of 4: the first (none) has left it
        turned = d({}, base(), loop(), True, None, None, 0, "/var/x.npz", compass_turned_deg=deg)["compass"]
    assert "4 of the last 4 views read 24.2 deg off (median)" in turned.message
    both = d({}, base(), loop(), True, None, None, 0, "/var/x.npz", compass_deviation_deg=10.4)["compass"]
    assert "10.4 deg" in both.message and "3 of the last 4 views read 25.0 deg off" in both.message
    lost = d({"compass": "port closed"}, base(), loop(), True, None, None, 0, "/var/x.npz",
             compass_turned_deg=12.0)["compass"]
    assert lost.level == "ERROR" and "turned" not in lost.message
    for _ in range(4):  # turned views leave the window as they age
        calm = d({}, base(), loop(), True, None, None, 0, "/var/x.npz")["compass"]
    assert "turned" not in calm.message


def test_a_late_loop_warns_and_failed_saves_and_recordings_are_errors():
    assert run(Diagnostics(), lp=loop(rate_held=False, rate_hz=11.0))["loop"].level == "WARN"
    assert "late" in run(Diagnostics(), lp=loop(lateness=0.08))["loop"].message
    out = run(Diagnostics(), error="run.mcap: [Errno 28] No space left on device", failures=3)
    assert out["recording"].level == "ERROR" and "No space left" in out["recording"].message
    assert out["storage"].level == "ERROR" and "3 attempts" in out["storage"].message
