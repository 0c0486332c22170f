"""Place recognition with a compass that errs, the way a photograph check runs it: one place cell per reference
panorama (``LandmarkVision().process(pano, heading, learn=True, is_panorama=True)`` then ``learn_cell``), queries
at the references' spots and 20-40 cm away (``--off``) at random headings, the compass reading off by +-E degrees
(random sign).

Ours (``place.compass_tolerance_deg``, 8 by default; the answer is the most active cell, ``PlaceCells.activity``,
as a check reads it) beside the same cells read by their highest P (the control: the threshold's activity alone),
beside the same cells without the tolerance (Eq. 1's azimuths as they are) and beside ORB (500 features, ratio
test: it reads no compass, so its figure does not move with E).
Figures: how often the right reference wins (the nearest one) and how often its P reaches RT at its own spot.
Photographs are JPEGs, taken in whatever light there was: ``--jpeg Q`` saves every panorama (references and
queries) as a JPEG of quality Q and reads it back; ``--light GAMMA,GAIN`` shows the queries in other light;
``--occluder``: a person 0.4 m away hides 40 degrees of each query; ``--blur SIGMA``: the queries are out of
focus or taken moving (a Gaussian blur of SIGMA panorama pixels; the references are sharp, as from a tripod);
``--tilt DEG``: the queries taken with the camera tilted (a hand-held camera, a robot on an uneven floor);
``--dim GAIN,SD``: every photograph (references and queries) taken in a dim room, its light scaled by GAIN and
sensor noise of SD grey levels added (a camera's gain turned up); ``--band TOP,BOTTOM``: the panoramas' 240 rows
span these elevations (degrees; 25,-35 by default, 4 rows a degree: another camera, or an unwrapping that squeezes
more of the sphere into the rows).

    python bench/compass.py [--refs 60] [--queries 80] [--errors 0,4,8] [--off 20,40] [--world two-rooms]
                            [--jpeg 75] [--light 1.4,0.7] [--occluder] [--blur 1.5] [--tilt 2] [--dim 0.5,4]
                            [--band 60,-60] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from common import OrbPeer, best_cell  # noqa: E402

from robotd.model.params import VisionParams  # noqa: E402
from robotd.model.places import PlaceCells  # noqa: E402
from robotd.model.vision import LandmarkVision  # noqa: E402
from sim_backend.body import heading_from_theta  # noqa: E402
from sim_backend.camera import MirrorGeometry, PanoramicCamera  # noqa: E402
from sim_backend.world import World  # noqa: E402


def heading(theta: float) -> float:
    return float(heading_from_theta(theta))


def spread(free: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` reference positions spread over the free floor (farthest-point sampling)."""
    idx = [int(rng.integers(len(free)))]
    d = np.hypot(*(free - free[idx[0]]).T)
    for _ in range(n - 1):
        j = int(np.argmax(d))
        idx.append(j)
        d = np.minimum(d, np.hypot(*(free - free[j]).T))
    return free[idx]


# A wrong answer more than this from the right reference is a gross error (another part of the room or another
# room), not a neighbour: the references are spread about 0.5 m apart (60 in 16-36 m^2)
GROSS_M = 1.0


def most_active(cells: PlaceCells, L: np.ndarray, theta: np.ndarray) -> int:
    """What a check reads: the cell of highest ``activity`` (the model's winner, or its best guess below RT)."""
    a = cells.activity(L, theta)
    assert int(np.argmax(a)) == best_cell(cells, L, theta)
    return int(np.argmax(a))


def highest_p(cells: PlaceCells, L: np.ndarray, theta: np.ndarray) -> int:
    """The control: the cell of highest P (the threshold's activity alone; ``activity`` before it took in the
    competition at RT)."""
    return int(np.argmax(cells.scores(L, theta)[0]))


def tilted_camera(world: World, tilt_deg: float, struts: tuple[float, ...] = (),
                  g: MirrorGeometry | None = None) -> tuple[PanoramicCamera, int]:
    """A camera like the references' (geometry ``g``) whose panorama reaches ``margin`` rows further up and down
    (the same rows per degree of elevation), and that margin: a tilted view's band is cut from it (``tilted``),
    showing what a real tilted camera sees beyond the level band rather than its edge rows repeated."""
    g = g or MirrorGeometry()
    per_deg = (g.pano_height - 1) / (g.elev_top_deg - g.elev_bottom_deg)
    m = int(np.ceil(tilt_deg * per_deg)) + 2
    ext = replace(g, pano_height=g.pano_height + 2 * m, elev_top_deg=g.elev_top_deg + m / per_deg,
                  elev_bottom_deg=g.elev_bottom_deg - m / per_deg)
    return PanoramicCamera(world, geometry=ext, seed=5, struts=struts), m


def tilted(wide: np.ndarray, tilt_deg: float, toward: float, margin: int, g: MirrorGeometry | None = None
           ) -> np.ndarray:
    """The level-sized panorama of a camera tilted by ``tilt_deg`` towards the bearing ``toward`` (radians from
    column 0), cut from ``wide`` (``tilted_camera``'s, ``margin`` rows more at the top and the bottom): the horizon
    becomes a sine, each column moved up or down by ``tilt_deg * cos(bearing - toward)`` degrees of elevation
    (sub-pixel, bilinear; a small tilt's rotation of the view about the axis is left out)."""
    g = g or MirrorGeometry()
    per_deg = (g.pano_height - 1) / (g.elev_top_deg - g.elev_bottom_deg)
    rows, cols = np.mgrid[0:g.pano_height, 0:wide.shape[1]].astype(np.float32)
    shift = (tilt_deg * per_deg * np.cos(2 * np.pi * cols[0] / wide.shape[1] - toward)).astype(np.float32)
    return cv2.remap(wide, cols, rows + margin - shift[None, :], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def photo(pano: np.ndarray, jpeg_quality: int = 100, gamma: float = 1.0, gain: float = 1.0,
          blur: float = 0.0, dim: tuple[float, float, np.random.Generator] | None = None) -> np.ndarray:
    """A panorama as a photograph check may have it: taken in a dim room (``dim``: its light scaled by a gain,
    then sensor noise of that sd in grey levels, from that generator), in other light (``gamma``, then ``gain``),
    out of focus (a Gaussian blur of ``blur`` pixels), then saved as a JPEG of ``jpeg_quality`` (100: not
    compressed) and read back. (Relit pixels are rounded: truncating them darkened every one by half a grey level
    on average.)"""
    if dim is not None:
        k, sd, rng = dim
        pano = np.clip(np.rint(pano * k + rng.normal(0.0, sd, pano.shape)), 0, 255).astype(np.uint8)
    if (gamma, gain) != (1.0, 1.0):
        pano = np.clip(np.rint(255.0 * gain * (pano / 255.0) ** gamma), 0, 255).astype(np.uint8)
    if blur > 0:
        m = int(np.ceil(4 * blur))  # the panorama wraps round: blurred with its other end beside each edge
        wide = cv2.copyMakeBorder(pano, 0, 0, m, m, cv2.BORDER_WRAP)
        pano = np.ascontiguousarray(cv2.GaussianBlur(wide, (0, 0), blur, borderType=cv2.BORDER_REFLECT)[:, m:-m])
    if jpeg_quality >= 100:
        return pano
    ok, buf = cv2.imencode(".jpg", pano, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)


def run(world_name: str, n_refs: int, n_queries: int, errors: list[float],
        off_cm: tuple[float, float] = (20.0, 40.0), struts: tuple[float, ...] = (),
        vision_params: VisionParams | None = None, jpeg_quality: int = 100,
        light: tuple[float, float] = (1.0, 1.0), occluder: bool = False, blur: float = 0.0,
        tilt_deg: float = 0.0, dim: tuple[float, float] | None = None,
        band: tuple[float, float] | None = None) -> dict:
    """``struts``: the camera's mirror supports drawn in every panorama (bearings, degrees); ``vision_params``:
    the vision stage's parameters (default: ours); ``jpeg_quality``: every panorama saved as such a JPEG
    (100: none); ``light``: (gamma, gain) of the queries' light against the references'; ``occluder``: a person
    0.4 m from the camera hides 40 degrees of every query, on a random side (the references are taken clear);
    ``blur``: the queries blurred by a Gaussian of this many pixels (the references sharp); ``tilt_deg``: each
    query taken with the camera tilted by this much towards a random bearing (the references level); ``dim``:
    (gain, sd) of a dim room's light and sensor noise in every photograph; ``band``: the elevations (top, bottom,
    degrees) the panoramas' rows span."""
    cv2.setNumThreads(1)
    world = World.load(world_name)
    geom = MirrorGeometry() if band is None else replace(MirrorGeometry(), elev_top_deg=band[0],
                                                            elev_bottom_deg=band[1])
    cam = PanoramicCamera(world, seed=5, struts=struts, geometry=geom)
    dark = None if dim is None else (dim[0], dim[1], np.random.default_rng(400))  # (its own draws: the same poses)
    rng = np.random.default_rng(0)
    refs = spread(world.free_cells(0.3), n_refs, rng)
    vision = LandmarkVision(vision_params)
    views, panos = [], []
    for k, (x, y) in enumerate(refs):
        th = rng.uniform(-np.pi, np.pi)
        panos.append(photo(cam.panorama(x, y, th, frame=k), jpeg_quality, dim=dark))
        views.append(vision.process(panos[-1], heading(th), learn=True, is_panorama=True))
    peer = OrbPeer(panos)
    ours = PlaceCells(vision.n)
    literal = PlaceCells(vision.n, replace(ours.p, compass_tolerance_deg=0.0))
    for L, t in views:
        for cells in (ours, literal):
            cells.grow_landmarks(vision.n)
            cells.learn_cell(L, t)
    # the same query poses and frames for every error: only the compass reading changes
    q = np.random.default_rng(100)
    sides = np.random.default_rng(200)
    tilts = np.random.default_rng(300)  # (drawn apart too: the same poses and frames whatever the tilt)
    if tilt_deg > 0:
        wide_cam, margin = tilted_camera(world, tilt_deg, struts, geom)

    def shoot(x: float, y: float, th: float, frame: int, person) -> np.ndarray:
        """A query's panorama: level, or cut tilted from the taller one."""
        if tilt_deg <= 0:
            return cam.panorama(x, y, th, frame=frame, occluder=person)
        return tilted(wide_cam.panorama(x, y, th, frame=frame, occluder=person), tilt_deg,
                      float(tilts.uniform(0, 2 * np.pi)), margin, geom)

    queries = []
    for i in range(n_queries):
        k = int(q.integers(n_refs))
        x, y = refs[k]
        for _ in range(50):
            r, a = q.uniform(off_cm[0] / 100, off_cm[1] / 100), q.uniform(0, 2 * np.pi)
            nx, ny = x + r * np.cos(a), y + r * np.sin(a)
            if world.clearance(np.array([[nx, ny]]))[0] >= 0.2:
                break
        near = int(np.argmin(np.hypot(refs[:, 0] - nx, refs[:, 1] - ny)))
        # (its side drawn apart: the queries' poses and frames are the same with and without it, a paired test)
        person = (sides.uniform(0, 2 * np.pi), np.radians(20.0)) if occluder else None
        at = (k, photo(shoot(x, y, th := q.uniform(-np.pi, np.pi), 1000 + i, person), jpeg_quality, *light, blur,
                       dark), heading(th))
        off = (near, photo(shoot(nx, ny, th2 := q.uniform(-np.pi, np.pi), 3000 + i, person), jpeg_quality, *light,
                           blur, dark), heading(th2))
        queries.append((at, off, float(q.choice([-1.0, 1.0]))))
    def gross(taken: int, right: int) -> bool:
        """A wrong answer that is no neighbour: the reference taken is more than GROSS_M from the right one."""
        return bool(np.hypot(*(refs[taken] - refs[right])) > GROSS_M)

    orb_at = float(np.mean([peer.best(a[1]) == a[0] for a, _, _ in queries]))
    orb_taken = [(peer.best(o[1]), o[0]) for _, o, _ in queries]
    orb_off = float(np.mean([t == r for t, r in orb_taken]))
    orb_gross = float(np.mean([gross(t, r) for t, r in orb_taken]))
    rt = ours.p.rt
    rows = []
    for err in errors:
        row: dict = {"compass_error_deg": err}
        for name, cells, answer in (("ours", ours, most_active), ("highest_p", ours, highest_p),
                                    ("no_tolerance", literal, most_active)):
            win_at, rt_at, win_off, gross_off = [], [], [], []
            for (k, pano, h), (near, pano2, h2), sign in queries:
                view = vision.process(pano, h + sign * err, learn=False, is_panorama=True)
                win_at.append(answer(cells, *view) == k)
                rt_at.append(cells.activity(*view)[k] >= rt)
                taken = answer(cells, *vision.process(pano2, h2 + sign * err, learn=False, is_panorama=True))
                win_off.append(taken == near)
                gross_off.append(gross(taken, near))
            row[name] = {"right_at_spot": float(np.mean(win_at)), "rt_at_spot": float(np.mean(rt_at)),
                         "right_off_spot": float(np.mean(win_off)), "gross_off_spot": float(np.mean(gross_off))}
        rows.append(row)
    return {"world": world_name, "references": n_refs, "queries": n_queries, "off_spot_cm": list(off_cm),
            "jpeg_quality": jpeg_quality, "query_light_gamma_gain": list(light), "occluder": occluder,
            "query_blur_px": blur, "query_tilt_deg": tilt_deg, "dim_gain_sd": None if dim is None else list(dim),
            "band_deg": [geom.elev_top_deg, geom.elev_bottom_deg],
            "tolerance_deg": ours.p.compass_tolerance_deg, "rows": rows,
            "gross_m": GROSS_M, "peer_orb": {"right_at_spot": orb_at, "right_off_spot": orb_off,
                                             "gross_off_spot": orb_gross}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="two-rooms")
    ap.add_argument("--refs", type=int, default=60)
    ap.add_argument("--queries", type=int, default=80)
    ap.add_argument("--errors", default="0,4,8")
    ap.add_argument("--off", default="20,40", help="how far from a reference the off-spot queries are, cm: MIN,MAX")
    ap.add_argument("--jpeg", type=int, default=100, help="every panorama saved as a JPEG of this quality (100: none)")
    ap.add_argument("--light", default="1,1", help="the queries' light against the references': GAMMA,GAIN")
    ap.add_argument("--occluder", action="store_true", help="a person hides 40 degrees of every query")
    ap.add_argument("--blur", type=float, default=0.0, help="the queries blurred by a Gaussian of SIGMA pixels")
    ap.add_argument("--tilt", type=float, default=0.0,
                    help="each query taken with the camera tilted by DEG towards a random bearing (references level)")
    ap.add_argument("--dim", default=None,
                    help="every photograph taken in a dim room: its light scaled by GAIN, sensor noise of SD grey "
                         "levels added: GAIN,SD")
    ap.add_argument("--band", default=None,
                    help="the elevations the panoramas' rows span, degrees: TOP,BOTTOM (default 25,-35)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    dim = band = None
    if a.dim is not None:
        try:
            dim = tuple(float(v) for v in a.dim.split(","))
        except ValueError:
            ap.error(f"--dim {a.dim!r}: two numbers, GAIN,SD (e.g. 0.5,4)")
        if len(dim) != 2 or not (0 < dim[0] <= 1 and 0 <= dim[1] <= 50):
            ap.error(f"--dim {a.dim!r}: GAIN in (0, 1], SD in [0, 50] grey levels")
    if a.band is not None:
        try:
            band = tuple(float(v) for v in a.band.split(","))
        except ValueError:
            ap.error(f"--band {a.band!r}: two elevations in degrees, TOP,BOTTOM (e.g. 60,-60)")
        if len(band) != 2 or not -90 <= band[1] < 0 < band[0] <= 90:
            ap.error(f"--band {a.band!r}: TOP in (0, 90], BOTTOM in [-90, 0): the horizon within the band")
    if not 0 <= a.blur <= 20:
        ap.error(f"--blur {a.blur:g}: a Gaussian's sigma in pixels, 0 to 20")
    if not 0 <= a.tilt <= 10:
        ap.error(f"--tilt {a.tilt:g}: degrees, 0 to 10 (the camera's panorama spans 60 degrees of elevation, "
                 "or --band's)")
    if not 1 <= a.jpeg <= 100:
        ap.error(f"--jpeg {a.jpeg}: a JPEG quality, 1 to 100")
    try:
        gamma, gain = (float(v) for v in a.light.split(","))
    except ValueError:
        ap.error(f"--light {a.light!r}: two numbers, GAMMA,GAIN (e.g. 1.4,0.7)")
    if not (gamma > 0 and gain > 0):
        ap.error(f"--light {a.light!r}: gamma and gain above 0")
    if a.refs < 2 or a.queries < 1:
        ap.error(f"--refs {a.refs} --queries {a.queries}: at least 2 references and 1 query")
    try:
        errors = [float(e) for e in a.errors.split(",")]
    except ValueError:
        ap.error(f"--errors {a.errors!r}: degrees, comma-separated (e.g. 0,4,8)")
    try:
        lo, hi = (float(v) for v in a.off.split(","))
    except ValueError:
        ap.error(f"--off {a.off!r}: two distances in cm, MIN,MAX (e.g. 20,40)")
    if not 0 <= lo <= hi:
        ap.error(f"--off {a.off!r}: 0 <= MIN <= MAX")
    res = run(a.world, a.refs, a.queries, errors, (lo, hi), jpeg_quality=a.jpeg, light=(gamma, gain),
              occluder=a.occluder, blur=a.blur, tilt_deg=a.tilt, dim=dim, band=band)
    span = f"{lo:g}-{hi:g} cm"
    if a.json:
        print(json.dumps(res))
        return 0
    taken = "" if a.jpeg == 100 else f", JPEG quality {a.jpeg}"
    taken += "" if (gamma, gain) == (1.0, 1.0) else f", queries in other light (gamma {gamma:g}, gain {gain:g})"
    taken += ", a person hiding 40° of each query" if a.occluder else ""
    taken += f", queries blurred ({a.blur:g} px)" if a.blur else ""
    taken += f", queries tilted {a.tilt:g}°" if a.tilt else ""
    taken += f", every photograph dim (gain {dim[0]:g}, noise sd {dim[1]:g})" if dim else ""
    taken += f", panoramas spanning {band[0]:g}° to {band[1]:g}° of elevation" if band else ""
    print(f"place recognition with a compass off, {res['world']}, {res['references']} references, "
          f"{res['queries']} queries{taken} (right reference wins / P >= RT at its spot; right one {span} away)")
    print(f"  {'compass off':>11}  {'ours (tolerance ' + format(res['tolerance_deg'], 'g') + ')':>28}  "
          f"{'control: the highest P':>28}  {'without the tolerance':>28}")
    for r in res["rows"]:
        cells = [f"{100 * r[n]['right_at_spot']:5.1f} / {100 * r[n]['rt_at_spot']:5.1f} ; "
                 f"{100 * r[n]['right_off_spot']:5.1f} %" for n in ("ours", "highest_p", "no_tolerance")]
        print(f"  {r['compass_error_deg']:>9g}°  {cells[0]:>28}  {cells[1]:>28}  {cells[2]:>28}")
    o = res["peer_orb"]
    print(f"  peer: ORB 500 + ratio test (no compass): {100 * o['right_at_spot']:5.1f} % at the spot, "
          f"{100 * o['right_off_spot']:5.1f} % {span} away")
    ours_gross = " / ".join(f"{100 * r['ours']['gross_off_spot']:.1f}" for r in res["rows"])
    errs = " / ".join(f"{r['compass_error_deg']:g}" for r in res["rows"])
    print(f"  gross errors {span} away (the reference taken more than {res['gross_m']:g} m from the right one): "
          f"ours {ours_gross} % (compass off {errs}°), ORB {100 * o['gross_off_spot']:.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
