"""Place recognition on your own photographs (``robotd photos MANIFEST``): would the model know these places?

A researcher with a 360° camera photographs a room at known positions and asks what the robot would make of it
before the robot drives there. The check runs the model's own stages, the way the issue's photograph check does:
``LandmarkVision().process(image, heading, learn=True, is_panorama=True)`` and ``PlaceCells.learn_cell`` once per
reference photograph (one place cell each), then each query photograph with learning off; its answer is the
most active cell (``PlaceCells.activity``: the model's winner, or its best guess below RT). A query is answered
right when that cell is the reference nearest to where the query was taken. Beside it, the same photographs
through ORB (500 features, Lowe's ratio test; it reads no compass), a matcher with no model of places, so a
figure can be read against what a plain feature matcher makes of the same images.

The manifest is a CSV file with a header: ``file,x,y,heading_deg,role`` (``role`` is ``ref`` or ``query``;
``x``, ``y`` in metres in any frame of the room; ``heading_deg`` the compass reading the photograph was taken
with, degrees clockwise from north, of the panorama's column 0 (the robot's front); files relative to the
manifest's folder). Images are unwrapped panoramas (the paper's 1500 x 240, any size the vision stage takes),
grey or colour, any format OpenCV reads; ``frames=True`` takes the camera's circular frames instead, unwrapped
with the ``[camera] mirror_*`` geometry; ``equirect=True`` full 360 x 180 equirectangular images (a consumer 360°
camera's export), cut to the panorama's band of elevations (``BAND_DEG``) and resized to 1500 x 240.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass

import numpy as np

from .errors import UsageError
from .model.params import MirrorParams, ModelParams
from .model.places import PlaceCells
from .model.vision import LandmarkVision, as_8bit, as_grey

COLUMNS = ("file", "x", "y", "heading_deg", "role")
ROLES = ("ref", "query")
# A wrong answer whose reference lies more than this from the right one is a gross error (another part of the
# room, another room), not a neighbour taken for the right place (bench/compass.py reads its references so)
GROSS_M = 1.0
# Queries grouped by their distance to the nearest reference (m): recognition is sure at a reference's own spot
# and fades with distance (Fig. 2's place field), so one overall figure hides where it holds
DISTANCE_BINS_M = (0.0, 0.25, 0.5, 1.0, math.inf)
# The band of elevations a panorama holds, degrees above (+) and below (-) the horizon: the simulator's camera
# (sim_backend.camera.MirrorGeometry) and so every figure of the project, 60 degrees over the paper's 240 rows
BAND_DEG = (25.0, -35.0)
PANORAMA = (1500, 240)  # section 2: width x height
MIRROR_HINT_BELOW = 0.2  # with fewer queries than this at RT, `robotd photos` reads them flipped too (mirror_hint)


@dataclass(frozen=True)
class Photo:
    path: str  # as the manifest gives it (relative to its folder, or absolute)
    x: float
    y: float
    heading_deg: float
    role: str
    line: int  # the manifest's line, for errors


def read_manifest(path: str) -> list[Photo]:
    """The manifest's rows, or a UsageError naming the line and column at fault."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise UsageError(f"{path}: cannot read the manifest ({e.strerror or e})") from None
    except UnicodeDecodeError:
        raise UsageError(f"{path}: not a text (UTF-8) CSV file") from None
    lines = [(n, r) for n, r in enumerate(rows, 1) if any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not lines:
        raise UsageError(f"{path}: empty; a header {','.join(COLUMNS)} and one row a photograph expected")
    head_line, header = lines[0]
    header = [h.strip().lower() for h in header]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise UsageError(f"{path}:{head_line}: the header lacks {', '.join(missing)} "
                         f"(expected the columns {','.join(COLUMNS)}; got {','.join(header)})")
    col = {c: header.index(c) for c in COLUMNS}
    photos = []
    for n, r in lines[1:]:
        if len(r) < len(header):
            raise UsageError(f"{path}:{n}: {len(r)} fields, the header has {len(header)}")
        vals = {c: r[i].strip() for c, i in col.items()}
        nums = {}
        for c in ("x", "y", "heading_deg"):
            try:
                nums[c] = float(vals[c])
            except ValueError:
                raise UsageError(f"{path}:{n}: {c} = {vals[c]!r} is not a number") from None
            if not math.isfinite(nums[c]):
                raise UsageError(f"{path}:{n}: {c} = {vals[c]!r} is not finite")
        role = vals["role"].lower()
        if role not in ROLES:
            raise UsageError(f"{path}:{n}: role = {vals['role']!r}, not one of {', '.join(ROLES)}")
        if not vals["file"]:
            raise UsageError(f"{path}:{n}: no file named")
        photos.append(Photo(vals["file"], nums["x"], nums["y"], nums["heading_deg"] % 360.0, role, n))
    for role in ROLES:
        if not any(p.role == role for p in photos):
            raise UsageError(f"{path}: no {role} photograph (role = {role}); a check needs references and queries")
    seen: dict[str, int] = {}
    for p in photos:
        if p.role == "ref" and p.path in seen:
            raise UsageError(f"{path}:{p.line}: {p.path} is a reference already (line {seen[p.path]}): one place "
                             f"cell a photograph, at one position")
        if p.role == "ref":
            seen[p.path] = p.line
    if sum(p.role == "ref" for p in photos) < 2:
        raise UsageError(f"{path}: one reference photograph; a check needs at least two to choose between")
    return photos


def equirect_band(img: np.ndarray, band_deg: tuple[float, float] = BAND_DEG,
                  size: tuple[int, int] = PANORAMA) -> np.ndarray:
    """The panorama the vision stage takes, from a full equirectangular 360 x 180 degree image (a consumer 360°
    camera's export, 2:1): the rows from ``band_deg[0]`` down to ``band_deg[1]`` degrees of elevation, resized to
    ``size`` (area-averaged: a larger image is shrunk as a lens would integrate it). Columns stay as they are:
    bearing clockwise across the image, its column 0 the direction ``heading_deg`` names."""
    import cv2

    h, w = img.shape[:2]
    if not 1.6 <= w / h <= 2.4:
        raise ValueError(f"a {w}x{h} image is not equirectangular (360 x 180 degrees: twice as wide as high)")
    # the whole image first to the panorama's rows per degree (180 degrees: 720 rows for 240 over 60), then the
    # band's whole rows: no band edge falls between two rows
    full = int(round(size[1] * 180.0 / (band_deg[0] - band_deg[1])))
    top = int(round((90.0 - band_deg[0]) / 180.0 * full))
    shrink = size[0] < w or full < h
    scaled = cv2.resize(img, (size[0], full), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    return np.ascontiguousarray(scaled[top: top + size[1]])


def read_image(photo: Photo, base: str) -> np.ndarray:
    """The photograph's pixels as OpenCV reads them (8- or 16-bit, grey or colour), or a UsageError naming it."""
    import cv2

    full = photo.path if os.path.isabs(photo.path) else os.path.join(base, photo.path)
    if not os.path.isfile(full):
        raise UsageError(f"line {photo.line}: {full}: no such file")
    img = cv2.imread(full, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise UsageError(f"line {photo.line}: {full}: not an image OpenCV can read")
    return img


class OrbPeer:
    """A plain feature matcher on the same images: ORB (500 features) on each reference; a query is the reference
    with the most matches passing Lowe's ratio test (0.75) on Hamming distances. (The benches' peer too.)"""

    def __init__(self, references) -> None:
        import cv2

        self.orb = cv2.ORB.create(nfeatures=500)
        self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        self.descriptors = [self.orb.detectAndCompute(_grey(p), None)[1] for p in references]

    def best(self, image) -> int:
        """Index of the reference this image matches best (detection included, as a query costs it)."""
        _, d = self.orb.detectAndCompute(_grey(image), None)
        good = []
        for rd in self.descriptors:
            pairs = self.matcher.knnMatch(d, rd, k=2) if d is not None and rd is not None else []
            good.append(sum(1 for m in pairs if len(m) == 2 and m[0].distance < 0.75 * m[1].distance))
        return int(max(range(len(good)), key=good.__getitem__))


def _grey(img: np.ndarray) -> np.ndarray:
    """8-bit grey, as ORB takes it: the vision stage's own reading of an image (colour as BGR, OpenCV's order)."""
    return as_grey(as_8bit(img))


def check(photos: list[Photo], images: list[np.ndarray], params: ModelParams | None = None,
          mirror: MirrorParams | None = None, frames: bool = False, orb: bool = True, equirect: bool = False,
          mirrored: bool = False) -> dict:
    """One place cell per reference, then every query answered: per query and in all (see the module).
    ``equirect``: the images are full equirectangular ones, cut to the panorama's band first (``equirect_band``).
    ``mirrored``: the panoramas run counter-clockwise (left to right is a turn to the left, as some unwrapping
    tools write them; frames are unwrapped first): each is flipped left to right before the check. The model's
    columns run clockwise, so a mirrored set's azimuths disagree by twice the turn between two photographs. A
    check with under ``MIRROR_HINT_BELOW`` of its queries at RT is also read flipped, and ``mirror_hint`` says so
    when half or more are then at RT with the view turned by at most twice the compass tolerance
    (``at_rt_flipped``: that share)."""
    if frames and equirect:
        raise UsageError("photos: images are circular camera frames or equirectangular ones, not both")
    if equirect:
        cut = []
        for p, im in zip(photos, images, strict=True):
            try:
                cut.append(equirect_band(im))
            except ValueError as e:
                raise UsageError(f"line {p.line}: {p.path}: {e}") from None
        images = cut
    mp = params or ModelParams()
    vision = LandmarkVision(mp.vision, mirror)
    if mirrored:
        flipped = []
        for p, im in zip(photos, images, strict=True):
            try:
                flipped.append(np.ascontiguousarray((vision.unwrap(im) if frames else im)[:, ::-1]))
            except ValueError as e:
                raise UsageError(f"line {p.line}: {p.path}: {e}") from None
        images, frames = flipped, False
    refs = [(p, im) for p, im in zip(photos, images, strict=True) if p.role == "ref"]
    queries = [(p, im) for p, im in zip(photos, images, strict=True) if p.role == "query"]
    cells = PlaceCells(0, mp.place)

    def view(p: Photo, im: np.ndarray, learn: bool):
        try:
            return vision.process(im, p.heading_deg, learn=learn, is_panorama=not frames)
        except ValueError as e:
            raise UsageError(f"line {p.line}: {p.path}: {e}") from None

    for p, im in refs:
        L, th = view(p, im, True)
        cells.grow_landmarks(vision.n)
        cells.learn_cell(L, th)
    peer = OrbPeer([im if not frames else vision.unwrap(im) for _, im in refs]) if orb else None
    where = np.array([[p.x, p.y] for p, _ in refs])
    rt = cells.p.rt
    rows = []
    for p, im in queries:
        L, th = view(p, im, False)
        act = cells.activity(L, th)
        taken = int(np.argmax(act))
        turned = math.degrees(float(cells.last_rotation[0]))
        dist = np.hypot(where[:, 0] - p.x, where[:, 1] - p.y)
        near = int(np.argmin(dist))
        row = {"file": p.path, "line": p.line, "xy": [p.x, p.y], "nearest_ref": refs[near][0].path,
               "nearest_ref_m": float(dist[near]), "taken": refs[taken][0].path, "right": taken == near,
               "at_rt": bool(act[taken] >= rt), "activity": float(act[taken]),
               "taken_from_right_m": float(np.hypot(*(where[taken] - where[near]))), "view_turned_deg": turned}
        if peer is not None:
            o = peer.best(im if not frames else vision.unwrap(im))
            row["orb_taken"], row["orb_right"] = refs[o][0].path, o == near
            row["orb_taken_from_right_m"] = float(np.hypot(*(where[o] - where[near])))
        rows.append(row)
    summary = summarise(rows, orb)
    res: dict = {"references": len(refs), "queries": len(queries), "landmark_neurons": vision.n, "rt": rt,
           "reference_xy": {p.path: [p.x, p.y] for p, _ in refs},
           "compass_tolerance_deg": cells.p.compass_tolerance_deg, "compass_search_deg": cells.p.compass_search_deg,
           "gross_m": GROSS_M, "summary": summary, "by_distance": by_distance(rows, orb), "rows": rows}
    if not mirrored and rows and summary["at_rt"] < MIRROR_HINT_BELOW:
        # few queries recognised: panoramas unwrapped the other way round look exactly like this (their azimuths
        # disagree by twice the turn between two photographs); read flipped, the check says whether they are. Only
        # the queries at RT about as their compass reads them count (turned back by the search by at most twice
        # the tolerance: a random offset lands within 16 degrees 1 time in 11, within the search's 45 1 in 4)
        flip = check(photos, images, params, mirror, frames, orb=False, equirect=False, mirrored=True)["rows"]
        within = 2.0 * cells.p.compass_tolerance_deg
        share = sum(bool(r["at_rt"] and abs(r["view_turned_deg"]) <= within) for r in flip) / len(flip)
        if share >= 0.5 and share >= 2 * summary["at_rt"]:
            res["mirror_hint"] = {"at_rt_as_given": summary["at_rt"], "at_rt_flipped": share}
    return res


def summarise(rows: list[dict], orb: bool = True) -> dict:
    n = max(1, len(rows))
    out = {"queries": len(rows), "right": sum(r["right"] for r in rows) / n,
           "at_rt": sum(r["at_rt"] for r in rows) / n,
           "gross": sum(r["taken_from_right_m"] > GROSS_M for r in rows) / n,
           "views_turned": sum(r["view_turned_deg"] != 0.0 for r in rows)}
    if orb:
        out["orb_right"] = sum(r["orb_right"] for r in rows) / n
        out["orb_gross"] = sum(r["orb_taken_from_right_m"] > GROSS_M for r in rows) / n
    return out


def by_distance(rows: list[dict], orb: bool = True) -> list[dict]:
    """``summarise`` for the queries in each band of distance to their nearest reference (the bands with any)."""
    out = []
    for lo, hi in zip(DISTANCE_BINS_M[:-1], DISTANCE_BINS_M[1:], strict=True):
        sel = [r for r in rows if lo <= r["nearest_ref_m"] < hi]
        if sel:
            out.append({"from_m": lo, "to_m": None if math.isinf(hi) else hi, **summarise(sel, orb)})
    return out


def format_check(res: dict, verbose: bool = False) -> str:
    s = res["summary"]
    orb = "orb_right" in s
    lines = [f"place recognition on photographs: {res['references']} references (one place cell each), "
             f"{res['queries']} queries; {res['landmark_neurons']} landmark neurons; RT {res['rt']:g}, compass "
             f"tolerance {res['compass_tolerance_deg']:g} deg, search {res['compass_search_deg']:g} deg"]
    if verbose:
        lines.append(f"  {'query':<28} {'nearest ref':<28} {'m':>5}  {'ours took':<28} {'P/RT':>6}"
                     + (f"  {'ORB took':<28}" if orb else ""))
        for r in res["rows"]:
            mark = "ok" if r["right"] else f"{r['taken_from_right_m']:.2f} m off"
            lines.append(f"  {r['file']:<28} {r['nearest_ref']:<28} {r['nearest_ref_m']:5.2f}  "
                         f"{r['taken'] + ' ' + mark:<28} {'at RT' if r['at_rt'] else 'below':>6}"
                         + (f"  {r['orb_taken'] + (' ok' if r['orb_right'] else ''):<28}" if orb else ""))
    head = f"  {'nearest reference':<18} {'queries':>7}  {'ours right':>10} {'at RT':>6} {'gross':>6}"
    lines.append(head + (f"  {'ORB right':>9} {'gross':>6}" if orb else ""))
    for b in res["by_distance"] + [{"from_m": None, **s}]:
        if b["from_m"] is None:
            band = "all"
        elif b["to_m"] is None:
            band = f">= {b['from_m']:g} m"
        else:
            band = f"{b['from_m']:g}-{b['to_m']:g} m"
        lines.append(f"  {band:<18} {b['queries']:>7}  {100 * b['right']:9.1f}% {100 * b['at_rt']:5.1f}% "
                     f"{100 * b['gross']:5.1f}%" + (f"  {100 * b['orb_right']:8.1f}% {100 * b['orb_gross']:5.1f}%"
                                                   if orb else ""))
    lines.append(f"  (right: the most active cell is the reference nearest the query; gross: the one taken is more "
                 f"than {res['gross_m']:g} m from it; {s['views_turned']} views read beyond the compass tolerance "
                 f"and turned back)")
    hint = res.get("mirror_hint")
    if hint:
        lines.append(f"  read flipped left to right, {100 * hint['at_rt_flipped']:.0f}% of the queries are at RT (as "
                     f"given {100 * hint['at_rt_as_given']:.0f}%): do the panoramas' columns run counter-clockwise? "
                     "Try --mirrored")
    return "\n".join(lines)


def draw_check(res: dict, path: str, title: str = "robotd photos") -> str:
    """A plan of the check (PNG): the references, each query where it was taken, green when the model took it
    for its nearest reference, red with a line to the one it took otherwise; metres on both axes."""
    from .plot import Plot

    ref_xy = np.array(list(res["reference_xy"].values()), float)
    q_xy = np.array([r["xy"] for r in res["rows"]], float).reshape(-1, 2)
    pts = np.vstack([ref_xy, q_xy])
    lo, hi = pts.min(axis=0) - 0.3, pts.max(axis=0) + 0.3
    span = np.maximum(hi - lo, 0.5)
    width = 760
    plot_w = width - 90
    height = int(np.clip(plot_w * span[1] / span[0], 250, 900)) + 142  # metres the same length on both axes
    s = res["summary"]
    orb = f", ORB {100 * s['orb_right']:.0f} %" if "orb_right" in s else ""
    caption = (f"{res['references']} references, {res['queries']} queries: ours right {100 * s['right']:.0f} % "
               f"(at RT {100 * s['at_rt']:.0f} %){orb}")
    pl = Plot((float(lo[0]), float(lo[0] + span[0])), (float(lo[1]), float(lo[1] + span[1])), title, caption,
              "x (m)", "y (m)", size=(width, height))
    step = 0.5 if max(span) <= 5 else 1.0
    pl.ticks([float(v) + 0.0 for v in np.arange(np.ceil(lo[0] / step) * step, lo[0] + span[0], step)],
             [float(v) + 0.0 for v in np.arange(np.ceil(lo[1] / step) * step, lo[1] + span[1], step)], ".1f")
    green, red = (40, 160, 40), (40, 40, 220)
    wrong = [r for r in res["rows"] if not r["right"]]
    for k, r in enumerate(wrong):
        taken = res["reference_xy"][r["taken"]]
        pl.line([r["xy"][0], taken[0]], [r["xy"][1], taken[1]], red,
                "answered wrong: a line to the reference taken" if k == 0 else None)
    right = np.array([r["xy"] for r in res["rows"] if r["right"]], float).reshape(-1, 2)
    if len(right):
        pl.points(right[:, 0], right[:, 1], green, "query answered right (its nearest reference)")
    if wrong:
        bad = np.array([r["xy"] for r in wrong], float)
        pl.points(bad[:, 0], bad[:, 1], red)
    pl.points(ref_xy[:, 0], ref_xy[:, 1], (0, 0, 0), "reference (one place cell)", marker=6, filled=False)
    return pl.save(path)
