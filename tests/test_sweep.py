"""Experiment sweeps: the same jobs on local processes and on a loopback Dask cluster give identical results; a
sweep killed halfway resumes without redoing the jobs it had finished; bad parameters are refused by name."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robotd import sweep as S
from robotd.errors import UsageError
from tests.conftest import stop_processes, wait_until
from tests.test_daemon import free_port

SMALL = ["--experiment", "table1", "--landmarks", "abstract", "--param", "place.rt=0.95,0.97", "--seeds", "2",
         "--worlds", "one-room", "--cycles", "400", "--animats", "1"]
ROBOTD = [sys.executable, "-m", "robotd", "experiment", "sweep"]


def _results(d) -> dict:
    # a job's file is written as <name>.json.tmp and renamed when whole: only the renamed ones are results (listing a
    # .tmp and reading it after its rename was a race CI lost once)
    return {f: json.loads((d / f).read_text()) for f in sorted(os.listdir(d))
            if f.startswith("table1_") and f.endswith(".json")}


def test_parameters_are_read_as_their_fields_type_and_refused_by_name():
    assert S.parse_param("place.rt=0.95,0.97") == ("place.rt", [0.95, 0.97])
    assert S.parse_param("plan.strict=true,false") == ("plan.strict", [True, False])
    assert S.parse_param("place.recruit_after=1,3") == ("place.recruit_after", [1, 3])
    assert S.with_params({"place.rt": 0.95, "field.tau": 7.0}).place.rt == 0.95
    # what a run records of its model: the values given, and nothing at its default
    given = {"field.tau": 7.0, "motivation.source_cells": False, "place.rt": 0.95}
    assert S.changed_params(S.with_params(given)) == given and S.changed_params(S.with_params({})) == {}
    assert S.changed_params(S.with_params({"place.rt": S.ModelParams().place.rt})) == {}
    for bad, says in (("place.rt", "section.field=value"), ("plac.rt=1", "no parameter section"),
                      ("place.nope=1", "has no 'nope'"), ("plan.strict=maybe", "not a bool"),
                      ("place.rt=x", "not a float")):
        with pytest.raises(UsageError, match=says):
            S.parse_param(bad)
    # a value its stage refuses is refused before any job starts, naming the combination
    S.check_params([S.parse_param("place.rt=0.95,0.97"), S.parse_param("plan.strict=true,false")], "vision")
    for bad, says in (("place.rt=0.97,1.5", r"place.rt=1.5: .*must be in \(0, 1\]"),
                      ("place.compass_tolerance_deg=60", r"compass_tolerance_deg=60.0 must be in \[0, 45\]")):
        with pytest.raises(UsageError, match=says):
            S.check_params([S.parse_param(bad)], "vision")


def test_a_recognition_job_under_degraded_sensing_reports_its_growth_over_the_clean_run():
    # the control of a perturbation measured with a parameter changed (e.g. vision.max_blur_columns under
    # exposure_ms): the sweep's jobs take --noise as recognition does
    job = S.Job("recognition", "one-room", (("place.rt", 0.97),), 1, landmarks="abstract", cycles=300,
                noise="miss=0.2")
    assert job.name.endswith("_noise=miss=0.2_seed1")
    assert S.Job("recognition", "one-room", (), 1).name == "recognition_one-room_defaults_seed1"  # clean: as before
    r = S.run_job(job)
    f = r["figures"]
    assert r["noise"] == "miss=0.2" and f["clean_place_cells"] >= 1
    assert f["growth_over_clean"] == pytest.approx(f["place_cells"] / f["clean_place_cells"])
    rows = S.summarise({job.name: r})
    assert rows[0]["noise"] == "miss=0.2" and "noise miss=0.2" in S.format_summary(rows)


@pytest.mark.parametrize("extra,said", [(["--experiment", "goals", "--noise", "miss=0.1"], "only the recognition"),
                                        (["--experiment", "recognition", "--noise", "blur=1"], "unknown key 'blur'")])
def test_a_sweeps_noise_is_refused_before_any_job_runs(tmp_path, extra, said):
    r = subprocess.run([*ROBOTD, *extra, "--out", str(tmp_path / "s")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and said in r.stderr and not (tmp_path / "s").exists()


def test_goal_figures_are_read_from_the_goals_experiments_own_summary():
    from robotd.experiments import summarise_trials

    recs = [{"reached": True, "path_over_geodesic": 1.2, "heading_errors": [3.0], "collisions": 0},
            {"reached": False, "path_over_geodesic": None, "heading_errors": [], "collisions": 4}]
    figs = S.goal_figures({"motivations": {"eat": {"soft": summarise_trials(recs)}}})
    assert figs == {"eat_soft_success": 0.5, "eat_soft_path_over_geodesic": 1.2}


def test_a_sweep_on_a_loopback_dask_cluster_equals_the_local_one(tmp_path):
    pytest.importorskip("distributed")
    local, dask = tmp_path / "local", tmp_path / "dask"
    r = subprocess.run([*ROBOTD, *SMALL, "--out", str(local), "--workers", "2", "--json"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    port = free_port()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    dask_cli = os.path.join(os.path.dirname(sys.executable), "dask")
    procs = [subprocess.Popen([dask_cli, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    procs.append(subprocess.Popen([dask_cli, "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "2", "--nthreads",
                                   "1", "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL))
    try:
        r = subprocess.run([*ROBOTD, *SMALL, "--out", str(dask), "--executor", f"tcp://127.0.0.1:{port}", "--json"],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
    finally:
        stop_processes(procs, 20)
    a, b = _results(local), _results(dask)
    assert len(a) == 4 and a == b  # every job, field for field
    summary = json.loads(r.stdout)
    assert {row["params"]["place.rt"] for row in summary} == {0.95, 0.97} and all(s["seeds"] == 2 for s in summary)


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc: children, their children, ...)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            kids = [int(c) for t in os.listdir(f"/proc/{p}/task")
                    for c in Path(f"/proc/{p}/task/{t}/children").read_text().split()]
        except OSError:
            continue
        out += kids
        todo += kids
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[-1][0] != "Z"  # (a zombie has exited; its parent, init, reaps it)
    except OSError:
        return False


def test_a_killed_sweep_resumes_without_redoing_finished_jobs(tmp_path):
    out = tmp_path / "sweep"
    args = [*ROBOTD, *SMALL[:-4], "--cycles", "3000", "--animats", "1", "--out", str(out), "--workers", "1"]
    p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_until(lambda: len(_results(out)) >= 1 if out.exists() else False, timeout=120, interval=0.05)
        family = _descendants(p.pid)
        assert family  # its worker processes
        p.send_signal(signal.SIGKILL)
        p.wait(10)
    finally:
        p.kill()
    # no worker outlives the killed sweep (forked ones used to wait for ever on their own end of its pipes)
    assert wait_until(lambda: not any(_alive(q) for q in family), timeout=20, interval=0.1), \
        [q for q in family if _alive(q)]
    done = _results(out)
    assert 1 <= len(done) < 4  # killed halfway
    stamps = {f: os.stat(out / f).st_mtime_ns for f in done}
    time.sleep(0.05)
    r = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{len(done)} done already, {4 - len(done)} to run" in r.stderr
    after = _results(out)
    assert len(after) == 4 and all(os.stat(out / f).st_mtime_ns == t for f, t in stamps.items())
    assert all(after[f] == done[f] for f in done)
