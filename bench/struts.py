"""A camera that sees its own mirror supports: place recognition the way a photograph check runs it (bench/compass.py:
one place cell per reference panorama, queries at the references' spots and 20-40 cm away at random headings, an
exact compass), with dark supports drawn across every panorama at fixed bearings.

Ours (``vision.fixed_structure``: no focal points on what stays put in the panorama while the world turns) beside the
control (the same stage with it off) on the same panoramas, beside the same without supports, beside ORB (500
features, ratio test) on the panoramas with supports.

    python bench/struts.py [--world two-rooms] [--struts 3] [--refs 60] [--queries 80] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import compass  # noqa: E402

from robotd.model.params import VisionParams  # noqa: E402
from robotd.recognition import strut_bearings  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="two-rooms")
    ap.add_argument("--struts", type=int, default=3, help="supports, evenly spaced")
    ap.add_argument("--refs", type=int, default=60)
    ap.add_argument("--queries", type=int, default=80)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if not 1 <= a.struts <= 8 or a.refs < 2 or a.queries < 1:
        ap.error(f"--struts {a.struts} --refs {a.refs} --queries {a.queries}: 1-8 supports, at least 2 references "
                 f"and 1 query")
    bearings = strut_bearings(a.struts)
    off = VisionParams(fixed_structure=False)
    t0 = time.perf_counter()
    runs = {"ours": compass.run(a.world, a.refs, a.queries, [0.0], struts=bearings),
            "control_no_mask": compass.run(a.world, a.refs, a.queries, [0.0], struts=bearings, vision_params=off),
            "no_struts": compass.run(a.world, a.refs, a.queries, [0.0])}
    out = {"world": a.world, "struts_deg": list(bearings), "references": a.refs, "queries": a.queries,
           "seconds": time.perf_counter() - t0}
    for name, r in runs.items():
        out[name] = r["rows"][0]["ours"]
    out["peer_orb"] = runs["ours"]["peer_orb"]
    out["peer_orb_no_struts"] = runs["no_struts"]["peer_orb"]
    if a.json:
        print(json.dumps(out))
        return 0
    print(f"{a.struts} mirror supports at {', '.join(f'{b:g}' for b in bearings)} deg, {a.world}, {a.refs} references, "
          f"{a.queries} queries: the right reference wins at its spot / P >= RT there / the nearest wins 20-40 cm away")
    for name, label in (("ours", "ours (no focal points on the supports)"), ("control_no_mask", "control: mask off"),
                        ("no_struts", "ours, no supports in view")):
        r = out[name]
        print(f"  {label:40s} {100 * r['right_at_spot']:5.1f} / {100 * r['rt_at_spot']:5.1f} / "
              f"{100 * r['right_off_spot']:5.1f} %")
    for name, label in (("peer_orb", "peer: ORB, supports in view"), ("peer_orb_no_struts", "peer: ORB, no supports")):
        o = out[name]
        print(f"  {label:40s} {100 * o['right_at_spot']:5.1f} /   -   / {100 * o['right_off_spot']:5.1f} %")
    print(f"  ({out['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
