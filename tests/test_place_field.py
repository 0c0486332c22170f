"""Section 3 / Fig. 2: a place cell responds most where it was learned and less with distance (measured by
robotd.place_field on a short abstract-landmark run; the vision path is the recognition experiment's Probe)."""

import json

import cv2

from robotd.cli import main


def test_a_cell_is_most_active_where_it_was_learned_and_falls_off(tmp_path, capsys):
    out = tmp_path / "fig2.png"
    assert main(["experiment", "placefield", "--landmarks", "abstract", "--cycles", "2000", "--spots", "4",
                 "--json", "--out", str(out)]) == 0
    r = json.loads(capsys.readouterr().out)
    d, p = r["distances_cm"], r["p_median"]
    assert d[0] == 0 and p[0] >= 0.99 and p[0] == max(x for x in p if x is not None)
    near = [x for dd, x in zip(d, p, strict=True) if dd <= 30]
    assert all(a >= b for a, b in zip(near, near[1:], strict=False))  # falls with distance
    assert p[d.index(30)] < p[0] - 0.01
    # the control: from more than 1.5 m away the same cells are far below the threshold
    assert r["far_p_median"] < r["rt"] - 0.2
    assert 0 < r["within_rt_cm"] < 100
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 300
