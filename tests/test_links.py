"""Section 5: links reinforced by use and decaying without it, against fixed links (robotd.links)."""

import json

from robotd.cli import main


def test_reinforcement_and_decay_shape_the_links_and_the_outcome_is_reported(capsys):
    assert main(["experiment", "links", "--landmarks", "abstract", "--cycles", "2000", "--trials", "2",
                 "--timeout", "800", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["settings"]
    ours, fixed, fast = r["ours"], r["fixed"], r["fast_decay"]
    assert ours["links"] == fixed["links"] == fast["links"] > 0  # one path: the needs are off while exploring
    assert abs(fixed["link_mean"] - 0.9) < 1e-9 and fixed["links_above_init"] == 0.0  # every link as created
    assert ours["links_above_init"] > 0.0  # used links were reinforced past their initial value
    assert fast["link_mean"] < ours["link_mean"] - 0.05  # unused links relaxed towards the floor
    for row in r.values():
        assert set(row["needs"]) == {"eat", "drink", "rest"}
        assert all(n["runs"] == 2 for n in row["needs"].values())
