"""The results kept in bench/results stay readable by the code as it is now: the README's tables are read from
them (``goals-pool``, ``table1-pool``), so a change to a record reader that left them unreadable would leave
those tables with no source."""

import glob
import json
import os

import pytest

from robotd.experiments import pool_table1_records
from robotd.goal_records import pool_goal_records

RESULTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bench", "results")
GOAL_FILES = sorted(glob.glob(os.path.join(RESULTS, "*", "*.jsonl.gz")))
TABLE1_FILES = sorted(glob.glob(os.path.join(RESULTS, "table1-*", "*.jsonl")))


def test_there_are_kept_results_to_read():
    assert GOAL_FILES and TABLE1_FILES  # (a glob that found nothing would pass every test below)


@pytest.mark.parametrize("path", GOAL_FILES, ids=lambda p: os.path.relpath(p, RESULTS))
def test_kept_goal_records_pool(path):
    res = pool_goal_records([path])
    assert res["trials"] >= 1 and res["seeds"] and res["motivations"]
    assert "unrecorded" not in res["code_versions"]


@pytest.mark.parametrize("path", TABLE1_FILES, ids=lambda p: os.path.relpath(p, RESULTS))
def test_kept_table1_records_pool(path):
    with open(path) as f:
        lines = [json.loads(x) for x in f if x.strip()]
    res = pool_table1_records([path])
    assert sum(r["animats"] for r in res["worlds"].values()) == len(lines)
    assert sum(res["code_versions"].values()) == len(lines) and "unrecorded" not in res["code_versions"]
    for w, row in res["worlds"].items():
        mine = [x["ratio"][0] for x in lines if x["world"] == w]
        assert row["ratio"] == pytest.approx(sum(mine) / len(mine))


def test_kept_table1_records_draw_their_convergence_curve(tmp_path):
    import subprocess
    import sys

    import cv2

    out = tmp_path / "curve.png"
    r = subprocess.run([sys.executable, "-m", "robotd", "experiment", "table1-pool", *TABLE1_FILES, "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "convergence, one-room" in r.stdout, r.stderr
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 100 and img.shape[1] > 600 and img.std() > 5  # (not a blank page)
