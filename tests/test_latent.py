"""Section 5, latent learning: exploring with no needs still teaches where the sources are (measured by
robotd.latent, beside a robot that never explored)."""

import json

from robotd.cli import main


def test_exploring_without_needs_learns_the_sources_and_helps_reach_them(capsys):
    assert main(["experiment", "latent", "--landmarks", "abstract", "--cycles", "3000", "--trials", "3",
                 "--timeout", "1200", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    needs = r["needs"]
    assert set(needs) == {"eat", "drink", "rest"}
    # no need ever drove the exploration, yet transitions onto every source it passed were learned as goals
    assert sum(n["goal_transitions_learned"] > 0 for n in needs.values()) >= 2
    latent = sum(n["latent"]["reached"] for n in needs.values())
    naive = sum(n["naive"]["reached"] for n in needs.values())
    assert latent >= naive and latent >= 6
