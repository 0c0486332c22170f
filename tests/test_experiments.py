"""The experiment commands run end to end (small sizes; the full Table 1 is a benchmark, not a test)."""

import json
import re
import subprocess
import sys

import cv2
import numpy as np
import pytest

from robotd.experiments import PAPER_TABLE1, ExplorationRun, format_table1, table1

ABSTRACT = ExplorationRun(landmarks="abstract")  # the fast mode: these tests check the experiments' plumbing


def test_table1_counts_and_prints_beside_the_paper():
    res = table1(animats=2, cycles=400, workers=1, worlds=("one-room", "two-rooms"), run=ABSTRACT)
    for w, row in res["worlds"].items():
        assert 0 < row["nbp"] < row["nbt"] + row["nbp"]
        assert row["paper"]["ratio"] == PAPER_TABLE1[w][4]
    text = format_table1(res)
    assert "133.8" in text and "606.2" in text and "vs paper" in text


def test_table1_is_reproducible_for_a_seed():
    a = table1(animats=2, cycles=300, workers=1, worlds=("one-room",), seed=4, run=ABSTRACT)
    b = table1(animats=2, cycles=300, workers=1, worlds=("one-room",), seed=4, run=ABSTRACT)
    assert a["worlds"]["one-room"]["nbp"] == b["worlds"]["one-room"]["nbp"]
    assert a["worlds"]["one-room"]["nbt"] == b["worlds"]["one-room"]["nbt"]


def test_table1_runs_the_model_it_is_given_whole_in_one_process_or_several():
    """Every parameter given reaches the animats (not only the place cells'): the agent's own exploration speed
    changes the counts, and the table's animats are explore_world's with those parameters (a sweep's job)."""
    from robotd.experiments import explore_world
    from robotd.sweep import with_params

    fast = with_params({"field.speed": 0.5})
    small = {"animats": 2, "cycles": 600, "worlds": ("one-room",), "seed": 4, "run": ABSTRACT}
    base, quick = table1(workers=1, **small), table1(workers=1, params=fast, **small)
    assert quick["worlds"]["one-room"]["nbp"] != base["worlds"]["one-room"]["nbp"]
    pooled = table1(workers=2, params=fast, **small)["worlds"]["one-room"]
    keys = ("nbp", "nbt", "nbp_std")
    assert [pooled[k] for k in keys] == [quick["worlds"]["one-room"][k] for k in keys]
    job = explore_world("one-room", 2, 600, fast.place, 4, run=ABSTRACT, params=fast)  # (rt: the default's)
    assert quick["worlds"]["one-room"]["nbp"] == pytest.approx(float(np.mean(job["nbp"])))


def test_table1_records_go_on_where_a_run_stopped_and_refuse_another_run_s(tmp_path):
    """--records: an animat a line as it ends; the same command again runs only the animats the file lacks (a
    line cut by a kill is run again), and its table is the one a whole run gives; lines of other settings are
    refused by name."""
    import io

    path = str(tmp_path / "t1.jsonl")
    small = {"animats": 3, "cycles": 120, "workers": 1, "worlds": ("one-room",), "seed": 2, "run": ABSTRACT}
    whole = table1(records=path, **small)["worlds"]["one-room"]

    def read() -> list[str]:
        with open(path) as f:
            return f.read().splitlines()

    def timeless(text: list[str]) -> list[dict]:
        return [{k: v for k, v in json.loads(x).items() if k != "seconds"} for x in text]

    lines = read()
    assert len(lines) == 3 and len({json.loads(x)["seed"] for x in lines}) == 3
    assert json.loads(lines[0])["settings"]["cycles"] == 120 and json.loads(lines[0])["code"]
    keys = ("nbp", "nbt", "ratio", "nbp_std", "ratio_std")

    def again(text: str) -> tuple[dict, str]:
        with open(path, "w") as f:
            f.write(text)
        said = io.StringIO()
        row = table1(records=path, out=said, **small)["worlds"]["one-room"]
        return row, said.getvalue()

    row, said = again("\n".join(lines) + "\n")
    assert "3 animats done before, 0 to run" in said and [row[k] for k in keys] == [whole[k] for k in keys]
    row, said = again("\n".join(lines[:2]) + "\n" + lines[2][:40])  # killed while writing the third
    assert "2 animats done before, 1 to run (a last line cut short" in said
    assert [row[k] for k in keys] == pytest.approx([whole[k] for k in keys])
    assert timeless(read()) == timeless(lines)  # the cut line gone, the animat's whole line in its place
    with pytest.raises(ValueError, match=r"other settings.*'cycles': \(120, 150\)"):
        table1(records=path, **{**small, "cycles": 150})


def test_a_records_file_another_run_is_writing_is_refused(tmp_path):
    """Two commands given one --records file: the second is refused up front, naming the file, and the file is
    left as the first run has it; once that run has ended (its lock gone with it) the same command runs. (And a
    --shard that cannot be: without records, K > N, more shards than animats; a directory as the file.)"""
    import fcntl

    base = [sys.executable, "-m", "robotd", "experiment"]
    small = ["--landmarks", "abstract", "--cycles", "100", "--workers", "1"]
    t1, go = tmp_path / "t1.jsonl", tmp_path / "goals.jsonl"
    commands = {t1: [*base, "table1", *small, "--animats", "1", "--records", str(t1)],
                go: [*base, "goals", *small, "--trials", "1", "--seeds", "1", "--records", str(go)]}
    for path, cmd in commands.items():
        path.write_text('{"a line": "the first run wrote"}\n')
        with open(path, "a") as held:  # the first run, as the command holds it
            fcntl.flock(held.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and f"{path} is being written by another run" in r.stderr, r.stderr
        assert "Traceback" not in r.stderr and path.read_text() == '{"a line": "the first run wrote"}\n'
    t1.unlink()  # (its line is no table1 record: the control starts a new file)
    r = subprocess.run(commands[t1], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and len(t1.read_text().splitlines()) == 3, r.stderr  # (an animat a world)
    bare = commands[t1][:commands[t1].index("--records")]
    for more, said in ((["--shard", "1/2"], "add --records"), (["--shard", "3/2"], "needs 1 <= K <= N"),
                       (["--shard", "1/4", "--records", str(t1)], "more shards than the 3 animats"),
                       (["--records", str(tmp_path)], f"{tmp_path} cannot be written")):  # (a directory)
        r = subprocess.run([*bare, *more], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and said in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_table1_pool_reads_records_files_as_kept_whatever_the_code_is_now(tmp_path):
    """table1-pool: the shards of a table run apart (--shard K/N, a file each) give the table one run of them all
    gives; a file of other code is read (its version named, a mix flagged), where table1 --records refuses to go
    on with it; an animat twice or other settings are refused by name."""
    from robotd.experiments import pool_table1_records

    small = {"cycles": 150, "workers": 1, "worlds": ("one-room", "two-rooms"), "run": ABSTRACT, "seed": 2}
    a, b, c = (str(tmp_path / f"{n}.jsonl") for n in "abc")
    half = table1(animats=4, records=a, shard=(1, 2), **small)
    table1(animats=4, records=b, shard=(2, 2), **small)
    whole = table1(animats=4, records=c, **small)  # all of them, one run
    assert half["shard"] == "1/2" and [half["worlds"][w]["animats"] for w in small["worlds"]] == [2, 2]
    with open(a) as fa, open(b) as fb:
        assert {json.loads(x)["seed"] for x in fa} | {json.loads(x)["seed"] for x in fb} == {2, 3, 4, 5, 102, 103,
                                                                                              104, 105}
    pooled = pool_table1_records([a, b])
    keys = ("nbp", "nbt", "ratio", "nbp_std", "nbt_std", "ratio_std", "animats")
    for w in small["worlds"]:
        assert [pooled["worlds"][w][k] for k in keys] == pytest.approx([whole["worlds"][w][k] for k in keys])
    assert pooled["worlds"]["one-room"]["animats"] == 4 and list(pooled["code_versions"].values()) == [8]
    text = format_table1(pooled)
    assert "pooled from 2 records file(s): animats one-room 4, two-rooms 4" in text and "MORE THAN ONE" not in text
    with open(b) as f:  # b's animats as an older code made them
        older = [json.loads(x) | {"code": "0123456789ab"} for x in f.read().splitlines()]
    with open(b, "w") as f:
        f.write("".join(json.dumps(r) + "\n" for r in older))
    with pytest.raises(ValueError, match="by other code.*fingerprint 0123456789ab"):
        table1(animats=4, records=b, shard=(2, 2), **small)
    r = subprocess.run([sys.executable, "-m", "robotd", "experiment", "table1-pool", a, b, "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    mixed = json.loads(r.stdout)
    assert mixed["code_versions"]["0123456789ab"] == 4 and len(mixed["code_versions"]) == 2
    assert mixed["worlds"]["two-rooms"]["nbp"] == pytest.approx(whole["worlds"]["two-rooms"]["nbp"])
    assert "A TABLE OF MORE THAN ONE CODE" in format_table1(pool_table1_records([a, b]))
    with pytest.raises(ValueError, match=r"c.jsonl:\d+: \S+ seed \d+ is already in .*a.jsonl:\d+: the same animat"):
        pool_table1_records([a, c])
    table1(animats=1, records=str(tmp_path / "d.jsonl"), **{**small, "cycles": 120, "seed": 9})
    with pytest.raises(ValueError, match=r"d.jsonl:1: an animat run with other settings.*'cycles': \(120, 150\)"):
        pool_table1_records([a, str(tmp_path / "d.jsonl")])
    with open(a) as f:
        line = json.loads(f.readline())
    for bad, said in (({"nbp": ["many"]}, "could not convert"), ({"nbt": [1.0, 2.0]}, "nbt = .* is not one animat"),
                      ({"curve": [{"cycles": 10}]}, "KeyError"),
                      ({"settings": {"cycles": 150}}, "its settings lack rt")):
        (tmp_path / "bad.jsonl").write_text(json.dumps(line | bad) + "\n")
        with pytest.raises(ValueError, match=f"bad.jsonl:1: not a table1 record.*{said}"):
            pool_table1_records([str(tmp_path / "bad.jsonl")])
    (tmp_path / "e.jsonl").write_text('{"world": "one-room"}\n')
    r = subprocess.run([sys.executable, "-m", "robotd", "experiment", "table1-pool", str(tmp_path / "e.jsonl")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "e.jsonl:1: not a table1 record" in r.stderr and "Traceback" not in r.stderr


def test_table1_and_recognition_take_the_model_s_options_by_name_and_say_them():
    """``--param SECTION.FIELD=VALUE`` on table1 and recognition: the run's model, in the table's header and in
    its JSON (a run with the defaults names none); place.rt is table1's --rt, and a bad one is refused."""
    base = [sys.executable, "-m", "robotd", "experiment"]
    small = ["--landmarks", "abstract", "--cycles", "300"]
    r = subprocess.run([*base, "table1", *small, "--animats", "1", "--workers", "1", "--param", "field.speed=0.5"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "model parameters changed from the defaults: field.speed = 0.5" in r.stdout, r.stderr
    plain = subprocess.run([*base, "table1", *small, "--animats", "1", "--workers", "1", "--json"],
                           capture_output=True, text=True, timeout=120)
    fast = subprocess.run([*base, "table1", *small, "--animats", "1", "--workers", "1", "--json",
                           "--param", "field.speed=0.5"], capture_output=True, text=True, timeout=120)
    a, b = json.loads(plain.stdout), json.loads(fast.stdout)
    assert a["params"] == {} and b["params"] == {"field.speed": 0.5}
    assert a["worlds"]["one-room"]["nbp"] != b["worlds"]["one-room"]["nbp"]  # (the animats ran it)
    r = subprocess.run([*base, "recognition", *small, "--poses", "4", "--json", "--param", "map.max_jump_m=0"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["params"] == {"map.max_jump_m": 0.0}
    for sub, bad, said in (("table1", "place.rt=0.95", "the threshold is --rt"),
                           ("recognition", "map.nope=1", "has no 'nope'")):
        r = subprocess.run([*base, sub, *small, "--param", bad], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and said in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_experiment_cli_table1_json_and_figures(tmp_path):
    r = subprocess.run([sys.executable, "-m", "robotd", "experiment", "table1", "--animats", "2", "--cycles", "200",
                        "--workers", "1", "--json", "--landmarks", "abstract"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert set(res["worlds"]) == {"one-room", "two-rooms", "four-rooms"} and "200/200" not in r.stdout
    assert res["run"]["landmarks"] == "abstract"
    r = subprocess.run([sys.executable, "-m", "robotd", "experiment", "figures", "--out", str(tmp_path),
                        "--cycles", "1500", "--landmarks", "abstract"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    # each figure says what it shows and how the run went (progress on stderr)
    assert "exploring one-room: 1500/1500 cycles" in r.stderr
    outcome = r"goal run to \w+: (reached|FAILED \(not reached\)) in \d+ cycles, [\d.]+ m|no source learned"
    assert re.search(r"wrote fig5 \((" + outcome + ")", r.stderr)
    for name in ("fig3_place_regions", "fig5_cognitive_map", "fig6_diffusion", "fig7_field_sweep", "fig8_joystick"):
        img = cv2.imread(str(tmp_path / f"{name}.png"))
        assert img is not None and img.std() > 5  # something was drawn


def test_goals_experiment_small():
    from robotd.experiments import format_goals, goals

    res = goals(cycles=2000, trials=2, timeout=400, landmarks="abstract", seeds=2, workers=2)
    # in two processes (the seeds' explorations, then each need and mode's trials) exactly what one process gives
    serial = goals(cycles=2000, trials=2, timeout=400, landmarks="abstract", seeds=2, workers=1)
    assert res["motivations"] == serial["motivations"] and res["place_cells"] == serial["place_cells"]
    assert set(res["motivations"]) == {"eat", "drink", "rest"}
    assert res["seeds"] == [1, 2] and len(res["place_cells"]) == 2
    for row in res["motivations"].values():
        assert set(row) == {"soft", "strict", "random"}
        for r in row.values():
            assert r["runs"] == 4  # 2 starts x 2 seeds, pooled
            lo, hi = r["success_ci95"]
            assert 0.0 <= lo <= r["success_rate"] <= hi <= 1.0 and hi - lo > 0.3  # 4 runs: a wide interval
            if r["reached"]:
                q1, q3 = r["path_over_geodesic_iqr"]
                assert q1 <= r["path_over_geodesic_median"] <= q3
    assert set(res["soft_vs_strict"]) == {"eat", "drink", "rest"}
    text = format_goals(res)
    assert "path/geodesic" in text and "random" in text and "95% interval" in text


def test_the_random_walk_control_plans_nothing():
    """The goals experiment's control: the learned agent in goal mode with planning removed proposes no
    transition (it explores), and it still stops on its source."""
    import copy

    from robotd.experiments import SimRun

    run = SimRun("one-room", seed=3)
    run.run(2000)
    known = [k for k in run.agent.motivation.kinds if run.agent.motivation.goal_nodes[k]]
    assert known  # 2,000 cycles pass at least one source
    seen = {}
    for planning in (True, False):
        agent = copy.deepcopy(run.agent)
        agent.relocated()
        agent.planning = planning
        agent.learning = False
        agent.set_mode("goal", goal=known[0])
        trial = SimRun("one-room", seed=4, pose=(2.0, 2.0, 0.0), agent=agent)
        goal_cycles = planned = 0
        for _ in range(200):
            d = trial.step()[1]
            if d.mode != "goal":  # it reached the source and was sated
                break
            goal_cycles, planned = goal_cycles + 1, planned + bool(d.candidates)
        seen[planning] = (goal_cycles, planned)
    # the map knows the source; the control does not use it
    assert seen[True][0] >= 20 and seen[True][1] > 0.5 * seen[True][0]
    assert seen[False][0] >= 20 and seen[False][1] == 0


def test_table1_from_images_runs_frames_through_the_daemons_vision():
    res = table1(animats=1, cycles=60, workers=1, worlds=("one-room",), seed=2)
    assert res["run"]["landmarks"] == "vision"
    row = res["worlds"]["one-room"]
    assert row["nbp"] >= 2  # recruited from frames (60 cycles of a moving robot see more than one place)
    assert "vision landmarks" in format_table1(res)


def test_recognition_experiment_cli_reports_every_figure():
    r = subprocess.run([sys.executable, "-m", "robotd", "experiment", "recognition", "--landmarks", "abstract",
                        "--cycles", "1500", "--poses", "20", "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    for key in ("recognised", "same_winner", "p_by_distance_cm", "rotation_p_median", "rotation_p_p5", "place_cells",
                "second_half_recruited", "second_half_on_covered_ground", "coverage_first_half", "coverage_end"):
        assert key in res
    assert res["landmarks"] == "abstract" and set(res["p_by_distance_cm"]) == {"0", "5", "10", "20", "50"}
    assert 0.0 <= res["recognised"] <= 1.0 and res["place_cells"] > 5
    # the control: the winner is a cell learned near the query, far nearer than a cell taken at random
    assert res["winner_learned_m_median"] < 0.5 * res["chance_learned_m_median"]
    # abstract landmarks: the most active cell is the winner (place.abstract_eq1_competition), so both agree
    assert res["same_most_active"] == res["same_winner"]
    # abstract landmarks carry no camera noise: a second look from the same heading gives the same winner
    assert res["same_winner_one_heading"] == 1.0


def test_a_relocated_robot_links_nothing_to_where_it_was():
    """Carried across the room, the robot's first place is no transition from its last one, and the carry is
    no movement (its encoders are a new baseline)."""
    import copy

    from robotd.experiments import SimRun

    run = SimRun("one-room", seed=3, pose=(0.6, 0.6, 0.0))
    run.run(300)
    for relocate in (False, True):
        agent = copy.deepcopy(run.agent)
        if relocate:
            agent.relocated()
        before = int(agent.transitions.count[0])
        trial = SimRun("one-room", seed=4, pose=(3.4, 3.4, 2.0), agent=agent)
        for _ in range(agent.params.place.recruit_after):  # an unfamiliar view is a place after that many cycles
            _, d = trial.step()
            if d.place >= 0:
                break
        assert d.place >= 0 and d.place != run.agent.place
        if relocate:
            assert d.transition == -1 and int(agent.transitions.count[0]) == before
            assert np.hypot(*agent.motor.iv) < 0.05
        else:
            assert d.new_transition  # without it: a transition from the far corner, learned from a carry


def test_a_relocated_robot_draws_its_exploration_directions_anew():
    """A trial's cycles count from 0 again; the exploration direction held until a cycle of the exploration's own
    count (~2,000 here, ~30,000 after the goals experiment's exploration) must not hold through the trial: the
    random-walk control once drove in the exploration's last direction until it was stuck."""
    import copy

    from robotd.experiments import SimRun

    run = SimRun("one-room", seed=3)
    run.run(2000)
    agent = copy.deepcopy(run.agent)
    agent.relocated()
    agent.learning = False
    trial = SimRun("one-room", seed=4, pose=(2.0, 2.0, 0.0), agent=agent)
    hold = agent.params.explore.hold_cycles[1]
    draws, last = 0, agent._explore_until
    for _ in range(10 * hold):
        trial.step()
        draws, last = draws + (agent._explore_until != last), agent._explore_until
    assert draws >= 10  # a new direction at least every ``hold`` cycles (a detour, when stuck, draws one too)


def test_table1_curve_and_rt_sweep(capsys, tmp_path):
    from robotd.cli import main

    assert main(["experiment", "table1", "--landmarks", "abstract", "--animats", "2", "--cycles", "600",
                 "--workers", "1", "--curve", "--curve-every", "200", "--rt", "0.95,0.98", "--json",
                 "--out", str(tmp_path / "curve.png")]) == 0
    sweep = json.loads(capsys.readouterr().out)["rt_sweep"]
    for rt in ("0.95", "0.98"):  # one figure a threshold
        img = cv2.imread(str(tmp_path / f"curve_rt{rt}.png"))
        assert img is not None and img.shape[1] > 1000
    assert [r["rt"] for r in sweep] == [0.95, 0.98]
    for r in sweep:
        for row in r["worlds"].values():
            assert [p["cycles"] for p in row["curve"]] == [200, 400, 600]
            assert row["curve"][-1]["nbp"] == row["nbp"]  # the last point is the table's own count
            assert all(a["nbp"] <= b["nbp"] for a, b in zip(row["curve"], row["curve"][1:], strict=False))
    # a higher threshold recruits more places (section 3: "the higher the threshold, the more places")
    assert sum(w["nbp"] for w in sweep[1]["worlds"].values()) > sum(w["nbp"] for w in sweep[0]["worlds"].values())


def test_saturation_control_separates_cells_for_new_ground_from_cells_for_ground_covered():
    from robotd.recognition import saturation

    # the first half of the path runs along y = 0 from x = 0 to 1, the second half along y = 1
    traj = np.concatenate([np.column_stack([np.linspace(0, 1, 100), np.zeros(100)]),
                           np.column_stack([np.linspace(0, 1, 100), np.ones(100)])])
    # 4 cells at half time; then one beside the first half's path (covered) and two on the new ground
    cells = np.array([[0, 0], [0.3, 0], [0.6, 0], [0.9, 0], [0.5, 0.1], [0.2, 1.0], [0.8, 1.0]])
    free = np.array([[x, y] for x in np.linspace(0, 1, 11) for y in (0.0, 0.5, 1.0)])
    s = saturation(cells, traj, n_half=4, free=free, radius=0.25)
    assert s["second_half_recruited"] == pytest.approx(3 / 7)
    assert s["second_half_on_covered_ground"] == pytest.approx(1 / 7)
    assert s["coverage_first_half"] == pytest.approx(1 / 3) and s["coverage_end"] == pytest.approx(2 / 3)


def test_goal_trials_draw_their_own_turns():
    """Each goal trial is a copy of one explored agent: it must not copy the generator's state as well, or every
    start's random-walk control makes the same sequence of turns."""
    import copy

    from robotd.experiments import SimRun, goal_starts, goal_trial

    run = SimRun("one-room", seed=3)
    run.run(300)
    grid, cell, _, _ = goal_starts(run.sim.world, "eat", 1, np.random.default_rng(0))
    draws = []
    for k in range(3):
        agent = copy.deepcopy(run.agent)
        agent.relocated()
        agent.planning = agent.learning = False
        goal_trial(agent, "eat", "one-room", 1, k, (2.0, 2.0, 0.0), grid, cell, timeout=1, vision=False)
        draws.append(agent.rng.random())
    assert len(set(draws)) == 3  # copied with the agent, the three generators would be in one state
    agent = copy.deepcopy(run.agent)
    agent.relocated()
    agent.planning = agent.learning = False
    goal_trial(agent, "eat", "one-room", 1, 0, (2.0, 2.0, 0.0), grid, cell, timeout=1, vision=False)
    assert agent.rng.random() == draws[0]  # and a trial's seed fixes them: runs stay deterministic


def test_goal_records_of_runs_made_apart_pool_into_one_table(tmp_path):
    """Seeds run apart (two sessions, two machines) give, pooled from their record files, the table of one
    run of both seeds; a file of another experiment, a trial twice or a damaged line is refused by name."""
    from robotd.experiments import format_goals, goals
    from robotd.goal_records import pool_goal_records

    small = {"cycles": 1000, "trials": 2, "timeout": 150, "landmarks": "abstract", "workers": 1}
    both = goals(**small, seeds=2, records=str(tmp_path / "both.jsonl"))
    alone = goals(**small, seed=2, seeds=1, records=str(tmp_path / "s2.jsonl"))
    lines = (tmp_path / "both.jsonl").read_text().splitlines()
    assert len(lines) == 2 * 2 * 3 * 3  # seeds x starts x needs x modes, one line a trial
    (tmp_path / "s1.jsonl").write_text("\n".join(ln for ln in lines if json.loads(ln)["seed"] == 1) + "\n")
    pooled = pool_goal_records([str(tmp_path / "s1.jsonl"), str(tmp_path / "s2.jsonl")])
    assert pooled["motivations"] == both["motivations"] and pooled["seeds"] == [1, 2]
    assert pooled["place_cells"] == both["place_cells"] and alone["place_cells"] == both["place_cells"][1:]
    assert list(pooled["motivations"]) == list(both["motivations"])  # the needs in the run's order
    assert "pooled from 2 record file(s), seeds 1, 2" in format_goals(pooled)
    assert pooled["code_versions"] == [both["code"]] and "versions of the code" not in format_goals(pooled)
    import gzip  # the records are kept gzipped: pooled as they are kept
    with gzip.open(tmp_path / "s1.jsonl.gz", "wt", encoding="utf-8") as fh:
        fh.write((tmp_path / "s1.jsonl").read_text())
    gz = pool_goal_records([str(tmp_path / "s1.jsonl.gz"), str(tmp_path / "s2.jsonl")])
    assert gz.pop("pooled_from")[0].endswith("s1.jsonl.gz") and gz == {k: v for k, v in pooled.items()
                                                                        if k != "pooled_from"}
    assert any(r["reached"] for row in both["motivations"].values() for r in row.values())  # medians to compare
    # the path split at the last metre: the approach and what followed add up to the path; from within
    # LAST_METRE_M of the disc onto it is at least about that far, the approach at least about the geodesic
    # distance less it (within 0.1 m: a cycle's travel, 0.025 m, and the 5 cm grid of the geodesic distances)
    from robotd.experiments import LAST_METRE_M

    split = [json.loads(ln) for ln in lines if json.loads(ln)["last_metre_m"] is not None]
    assert split and all(json.loads(ln)["reached"] for ln in lines if json.loads(ln)["last_metre_m"] is not None)
    for rec in split:
        geo = rec["path_m"] / rec["path_over_geodesic"]
        approach = rec["approach_over_geodesic"] * (geo - LAST_METRE_M)
        assert approach + rec["last_metre_m"] == pytest.approx(rec["path_m"])
        assert rec["last_metre_m"] >= LAST_METRE_M - 0.1 and approach >= geo - LAST_METRE_M - 0.1
    r = subprocess.run([sys.executable, "-m", "robotd", "experiment", "goals-pool", str(tmp_path / "s1.jsonl"),
                        str(tmp_path / "s2.jsonl"), "--json"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["motivations"] == both["motivations"]

    with pytest.raises(ValueError, match="already in .*s1.jsonl:1: the same run twice"):
        pool_goal_records([str(tmp_path / "s1.jsonl"), str(tmp_path / "both.jsonl")])
    newer = json.loads(lines[0]) | {"seed": 9, "code": "0123456789ab"}  # a seed run after the model changed
    (tmp_path / "newer.jsonl").write_text(json.dumps(newer) + "\n")
    mixed = pool_goal_records([str(tmp_path / "s2.jsonl"), str(tmp_path / "newer.jsonl")])
    assert mixed["code_versions"] == sorted([both["code"], "0123456789ab"])
    assert "(made by 2 versions of the code: " in format_goals(mixed)
    other = json.loads(lines[0]) | {"world": "two-rooms", "seed": 9}
    (tmp_path / "other.jsonl").write_text(json.dumps(other) + "\n")
    with pytest.raises(ValueError, match=r"other.jsonl:1: .*world 'two-rooms' vs 'one-room'"):
        pool_goal_records([str(tmp_path / "s2.jsonl"), str(tmp_path / "other.jsonl")])
    assert json.loads(lines[0])["params"] == {}  # the defaults: nothing changed
    from robotd.sweep import model_fingerprint, with_params

    assert json.loads(lines[0])["model"] == model_fingerprint(with_params({}))  # (every record names its model)
    optioned = json.loads(lines[0]) | {"params": {"motivation.source_cells": False}, "seed": 9,  # another model
                                       "model": model_fingerprint(with_params({"motivation.source_cells": False}))}
    (tmp_path / "optioned.jsonl").write_text(json.dumps(optioned) + "\n")
    with pytest.raises(ValueError, match=r"optioned.jsonl:1: .*params \{'motivation.source_cells': False\} vs \{\}"):
        pool_goal_records([str(tmp_path / "s2.jsonl"), str(tmp_path / "optioned.jsonl")])
    # a record kept before records named their whole model (no "model"): its params are over the defaults of
    # before 2026-12-25, so a run of the three options then is today's default model, and one of the defaults then
    # is another
    then = {k: v for k, v in json.loads(lines[0]).items() if k != "model"}
    options = then | {"seed": 9, "params": {"map.max_jump_m": 2.5, "motivation.source_cells": True,
                                           "motivation.source_homing": True}}
    (tmp_path / "options-then.jsonl").write_text(json.dumps(options) + "\n")
    assert pool_goal_records([str(tmp_path / "s2.jsonl"), str(tmp_path / "options-then.jsonl")])["seeds"] == [2, 9]
    from robotd.sweep import FORMER_DEFAULTS  # the table names what differs from today's defaults

    assert pool_goal_records([str(tmp_path / "options-then.jsonl")])["params"] == {}
    (tmp_path / "defaults-then.jsonl").write_text(json.dumps(then | {"seed": 9}) + "\n")
    said = r"params \{'map.max_jump_m': 0.0, 'motivation.source_cells': False, 'motivation.source_homing': False\}"
    with pytest.raises(ValueError, match=r"defaults-then.jsonl:1: .*" + said + r" vs \{\}"):
        pool_goal_records([str(tmp_path / "s2.jsonl"), str(tmp_path / "defaults-then.jsonl")])
    older = {k: v for k, v in then.items() if k != "params"} | {"seed": 8}  # kept before params: the defaults then
    (tmp_path / "older.jsonl").write_text(json.dumps(older) + "\n")
    both_then = [str(tmp_path / "defaults-then.jsonl"), str(tmp_path / "older.jsonl")]
    assert pool_goal_records(both_then)["seeds"] == [8, 9]
    assert pool_goal_records(both_then)["params"] == FORMER_DEFAULTS
    (tmp_path / "cut.jsonl").write_text(lines[0][: len(lines[0]) // 2] + "\n")
    with pytest.raises(ValueError, match=r"cut.jsonl:1: not a goal trial record"):
        pool_goal_records([str(tmp_path / "cut.jsonl")])
    (tmp_path / "short.jsonl").write_text(json.dumps({k: v for k, v in json.loads(lines[0]).items() if k != "reached"}))
    with pytest.raises(ValueError, match=r"short.jsonl:1: not a goal trial record \(KeyError: 'reached'\)"):
        pool_goal_records([str(tmp_path / "short.jsonl")])
    for field, bad, said in (("reached", "yes", "reached = 'yes'"), ("heading_errors", 12.0, "heading_errors is not"),
                             ("path_over_geodesic", -1.0, "path_over_geodesic = "), ("collisions", 1.5, "collisions"),
                             ("last_metre_m", -0.5, "last_metre_m = ")):
        if field == "last_metre_m":  # a split of a trial that did not reach the source is refused too
            (tmp_path / "unreached.jsonl").write_text(json.dumps(json.loads(lines[0]) | {
                "reached": False, "path_over_geodesic": None, "last_metre_m": 1.0}) + "\n")
            with pytest.raises(ValueError, match=r"unreached.jsonl:1: .*last_metre_m = 1.0 for reached = False"):
                pool_goal_records([str(tmp_path / "unreached.jsonl")])
        (tmp_path / "odd.jsonl").write_text(json.dumps(json.loads(lines[0]) | {field: bad}) + "\n")
        with pytest.raises(ValueError, match=r"odd.jsonl:1: not a goal trial record \(TypeError: " + re.escape(said)):
            pool_goal_records([str(tmp_path / "odd.jsonl")])
    (tmp_path / "empty.jsonl").write_text("")
    with pytest.raises(ValueError, match="no trial records"):
        pool_goal_records([str(tmp_path / "empty.jsonl")])
    r = subprocess.run([sys.executable, "-m", "robotd", "experiment", "goals-pool", str(tmp_path / "nowhere.jsonl")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "nowhere.jsonl" in r.stderr and "Traceback" not in r.stderr


def test_goals_takes_the_model_s_options_by_name_and_records_them(tmp_path):
    """``robotd experiment goals --param SECTION.FIELD=VALUE``: the run's model, said in its table and kept in
    every record (so goals-pool refuses to mix it with the defaults'); a value its stage refuses, or several
    values, are refused before the run."""
    base = [sys.executable, "-m", "robotd", "experiment", "goals", "--landmarks", "abstract", "--cycles", "600",
            "--trials", "1", "--timeout", "100", "--workers", "1"]
    rec = tmp_path / "opt.jsonl"
    r = subprocess.run([*base, "--param", "motivation.source_cells=false", "--param", "map.max_jump_m=1.5",
                        "--records", str(rec)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "changed from the defaults: map.max_jump_m = 1.5, motivation.source_cells = False" in r.stdout
    kept = [json.loads(ln) for ln in rec.read_text().splitlines()]
    assert kept and all(k["params"] == {"map.max_jump_m": 1.5, "motivation.source_cells": False} for k in kept)
    for bad, said in (("map.max_jump_m=-1", "map.max_jump_m=-1.0"), ("place.rt=0.9,0.95", "one value here"),
                      ("motivation.nope=1", "has no 'nope'")):
        r = subprocess.run([*base, "--param", bad], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and said in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_the_random_walk_control_walks_the_same_without_frames():
    """The control's path does not depend on what it sees, so a vision run renders it no frames: the same trial
    with the camera on gives the same record to the last bit (if the control ever reads its view, this fails and
    the control must see again). Put down where it explored, the camera's trial recognises its places. A trial
    that plans still sees."""
    import copy

    from robotd.experiments import SimRun, goal_starts, goal_trial

    run = SimRun("one-room", seed=5, vision=True)
    run.run(300)
    pose = tuple(float(v) for v in run.sim.animats.pose[0])
    grid, cell, _, _ = goal_starts(run.sim.world, "eat", 1, np.random.default_rng(0))
    recs, places = {}, {}
    for camera in (None, True):
        agent = copy.deepcopy(run.agent)
        agent.relocated()
        agent.planning, agent.learning = False, False
        recs[camera] = goal_trial(agent, "eat", "one-room", 5, 0, pose, grid, cell, 150, True, camera=camera)
        places[camera] = agent.place
    assert recs[None].pop("camera") is False and recs[True].pop("camera") is True
    assert recs[None] == recs[True] and recs[True]["path_m"] > 1.0  # (it walked)
    assert places[True] >= 0  # the one with frames knew where it was
    agent = copy.deepcopy(run.agent)
    agent.relocated()
    agent.learning = False
    assert goal_trial(agent, "eat", "one-room", 5, 0, pose, grid, cell, 5, True)["camera"]


def test_the_code_fingerprint_reads_what_runs_not_what_is_said(tmp_path):
    """Records carry a fingerprint of the code a trial depends on: a docstring or comment corrected keeps it, a
    change to what runs (here one number of the model) gives another."""
    import shutil
    from pathlib import Path

    from robotd.goal_records import code_version, fingerprinted_files

    root = Path(__file__).resolve().parent.parent
    files = fingerprinted_files(root)
    assert root / "robotd/cycle.py" in files and root / "sim_backend/worlds/two-rooms.toml" in files
    for f in files:
        (tmp_path / f.relative_to(root)).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(f, tmp_path / f.relative_to(root))
    assert code_version(tmp_path) == code_version()
    field = tmp_path / "robotd/model/field.py"
    text = field.read_text()
    field.write_text(text.replace('"""', '"""Said otherwise. ', 1) + "\n# a comment\n")
    assert code_version(tmp_path) == code_version()
    params = tmp_path / "robotd/model/params.py"
    src = params.read_text()
    assert "rt: float = 0.97" in src
    params.write_text(src.replace("rt: float = 0.97", "rt: float = 0.98", 1))
    assert code_version(tmp_path) != code_version()
