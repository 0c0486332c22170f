"""``robotd photos``: place recognition on a user's own photographs, read from image files and a CSV manifest.

The photographs here are the simulator's rendered panoramas written to PNG and JPEG files, as a camera would
leave them; the check reads them back through the model's own stages."""

from __future__ import annotations

import csv
import json

import cv2
import numpy as np
import pytest

from robotd import cli
from robotd.photo_check import equirect_band
from sim_backend.body import heading_from_theta
from sim_backend.camera import PanoramicCamera
from sim_backend.world import World

HEADER = ["file", "x", "y", "heading_deg", "role"]


def _write(path, rows, header=HEADER):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def _shoot(tmp_path, frames: bool = False, compass_off_deg: float = 0.0, develop=None):
    """Six references spread over one room (JPEG), and at each a query at a new heading (PNG, another frame's
    noise), its compass reading off by ``compass_off_deg``; ``develop``: each image as it is written (a function
    of the rendered one): (manifest, {query file: its reference file})."""
    world = World.load("one-room")
    cam = PanoramicCamera(world, seed=5)
    rng = np.random.default_rng(3)
    spots = [(0.8, 0.8), (3.2, 0.8), (0.8, 3.2), (3.2, 3.2), (2.0, 2.0), (2.0, 3.3)]  # (the room: 0-4 m)
    render = cam.render if frames else cam.panorama

    def shoot(*a, **k):
        img = render(*a, **k)
        return img if develop is None else develop(img)

    rows, truth = [], {}
    for k, (x, y) in enumerate(spots):
        th = float(rng.uniform(-np.pi, np.pi))
        ref = f"ref{k}.jpg"
        img = shoot(x, y, th, frame=k)
        cv2.imwrite(str(tmp_path / ref), img if img.ndim == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
        rows.append([ref, x, y, float(heading_from_theta(th)), "ref"])
        th2 = float(rng.uniform(-np.pi, np.pi))
        q = f"q{k}.png"
        cv2.imwrite(str(tmp_path / q), shoot(x + 0.05, y, th2, frame=100 + k))
        rows.append([q, x + 0.05, y, (float(heading_from_theta(th2)) + compass_off_deg) % 360.0, "query"])
        truth[q] = ref
    manifest = tmp_path / "manifest.csv"
    _write(manifest, rows)
    return manifest, truth


def _run(argv, capsys) -> tuple[int, str, str]:
    code = cli.main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_each_place_is_recognised_again_from_its_photographs_at_another_heading(tmp_path, capsys):
    manifest, truth = _shoot(tmp_path)
    code, out, _ = _run(["photos", str(manifest), "--json"], capsys)
    assert code == 0
    res = json.loads(out)
    assert (res["references"], res["queries"]) == (6, 6)
    rows = {r["file"]: r for r in res["rows"]}
    assert {f: r["nearest_ref"] for f, r in rows.items()} == truth
    assert sum(r["right"] for r in rows.values()) >= 5
    assert sum(r["at_rt"] for r in rows.values()) >= 5
    assert res["summary"]["right"] == pytest.approx(np.mean([r["right"] for r in rows.values()]))
    assert "orb_right" in res["summary"] and all("orb_taken" in r for r in rows.values())
    assert res["by_distance"][0]["from_m"] == 0.0 and res["by_distance"][0]["queries"] == 6
    assert "mirror_hint" not in res  # (recognised as given: not read flipped)


def test_the_plan_is_drawn_where_asked_and_only_as_png(tmp_path, capsys):
    manifest, _ = _shoot(tmp_path)
    out = tmp_path / "plan.png"
    code, text, _ = _run(["photos", str(manifest), "--no-orb", "--out", str(out), "--json"], capsys)
    assert code == 0 and json.loads(text)["figure"] == str(out)
    img = cv2.imread(str(out))
    assert img is not None and img.shape[1] == 760 and (img < 250).any()
    code, _, err = _run(["photos", str(manifest), "--no-orb", "--out", str(tmp_path / "plan.jpg")], capsys)
    assert code == 2 and "PNG" in err


def test_the_check_reads_the_compass_a_reading_far_off_loses_the_places(tmp_path, capsys):
    """The control: the same photographs with every query's compass reading 120 degrees off, beyond the
    tolerance and the search: the azimuths no longer agree, so the places are no longer at RT."""
    manifest, _ = _shoot(tmp_path, compass_off_deg=120.0)
    code, out, _ = _run(["photos", str(manifest), "--json", "--no-orb"], capsys)
    assert code == 0
    res = json.loads(out)
    assert res["summary"]["at_rt"] <= 1 / 6
    assert "orb_right" not in res["summary"]
    assert "mirror_hint" not in res  # (read flipped, they are no better: no hint to flip them)


def _equirect(pano, height: int = 750):
    """A full equirectangular image (twice as wide as ``height``) holding the panorama's band (25 degrees above to
    35 below the horizon), a bright ceiling above it and a dark floor below, as a 360-degree camera exports."""
    top, bottom = round(65 / 180 * height), round(125 / 180 * height)
    out = np.empty((height, 2 * height), np.uint8)
    out[:top], out[bottom:] = 200, 60
    out[top:bottom] = cv2.resize(pano, (2 * height, bottom - top), interpolation=cv2.INTER_LINEAR)
    return out


def test_equirectangular_images_are_cut_to_the_panoramas_band(tmp_path, capsys):
    manifest, _ = _shoot(tmp_path, develop=_equirect)
    code, out, _ = _run(["photos", str(manifest), "--equirect", "--json", "--no-orb"], capsys)
    assert code == 0
    res = json.loads(out)
    assert res["summary"]["right"] >= 5 / 6 and res["summary"]["at_rt"] >= 5 / 6
    # the band cut is the panorama the camera rendered, row for row (within the resampling: 1.7-2.1 grey levels),
    # not the band a degree higher (9.6-9.7)
    pano = PanoramicCamera(World.load("one-room"), seed=5).panorama(2.0, 2.0, 0.3)
    for height in (750, 1500):  # shrunk a little, or by half
        cut = equirect_band(_equirect(pano, height)).astype(float)
        assert cut.shape == pano.shape and np.abs(cut - pano).mean() < 3.0
        assert np.abs(equirect_band(_equirect(pano, height), (26.0, -34.0)).astype(float) - pano).mean() > 6.0
    # a panorama is no equirectangular image: refused, naming it
    (tmp_path / "p").mkdir()
    pano, _ = _shoot(tmp_path / "p")
    code, _, err = _run(["photos", str(pano), "--equirect"], capsys)
    assert code == 2 and "not equirectangular" in err and "line 2" in err


def test_circular_camera_frames_are_unwrapped_with_the_mirror_geometry(tmp_path, capsys):
    manifest, _ = _shoot(tmp_path, frames=True)
    code, out, _ = _run(["photos", str(manifest), "--frames", "-v"], capsys)
    assert code == 0
    assert "q0.png" in out and "all" in out
    # panoramas read as circular frames are refused, naming the mirror's keys and the photograph's line
    (tmp_path / "p").mkdir()
    pano, _ = _shoot(tmp_path / "p")
    code, _, err = _run(["photos", str(pano), "--frames"], capsys)
    assert code == 2
    assert "mirror" in err and "line 2" in err


@pytest.mark.parametrize("header, rows, says", [
    (["file", "x", "heading_deg", "role"], [["a.png", 0, 0, "ref"]], "lacks y"),
    (HEADER, [["a.png", 0, "north", 0, "ref"]], "m.csv:2: y = 'north' is not a number"),
    (HEADER, [["a.png", 0, 0, "nan", "ref"]], "heading_deg = 'nan' is not finite"),
    (HEADER, [["a.png", 0, 0, 0, "reference"]], "role = 'reference'"),
    (HEADER, [["a.png", 0, 0, 0, "ref"], ["b.png", 1, 0, 0, "ref"]], "no query photograph"),
    (HEADER, [["a.png", 0, 0, 0, "ref"], ["b.png", 1, 0, 0, "query"]], "at least two"),
    (HEADER, [["a.png", 0, 0, 0, "ref"], ["b.png", 1, 0, 0, "ref"], ["c.png", 1, 0, 0, "query"]],
     "no such file"),
    (HEADER, [["a.png", 0, 0]], "3 fields"),
    (HEADER, [["a.png", 0, 0, 0, "ref"], ["a.png", 1, 0, 0, "ref"], ["c.png", 1, 0, 0, "query"]],
     "m.csv:3: a.png is a reference already (line 2)"),
])
def test_a_bad_manifest_is_one_line_naming_what_is_wrong(tmp_path, capsys, header, rows, says):
    m = tmp_path / "m.csv"
    _write(m, rows, header)
    code, _, err = _run(["photos", str(m)], capsys)
    assert code == 2
    assert says in err and err.count("\n") == 1


def test_a_file_that_is_no_image_or_too_small_is_named(tmp_path, capsys):
    (tmp_path / "a.png").write_bytes(b"not a png")
    cv2.imwrite(str(tmp_path / "b.png"), np.zeros((20, 40), np.uint8))
    cv2.imwrite(str(tmp_path / "c.png"), np.zeros((240, 1500), np.uint8))
    m = tmp_path / "m.csv"
    _write(m, [["a.png", 0, 0, 0, "ref"], ["b.png", 1, 0, 0, "ref"], ["c.png", 1, 0, 0, "query"]])
    code, _, err = _run(["photos", str(m)], capsys)
    assert code == 2 and "line 2" in err and "not an image" in err
    _write(m, [["b.png", 0, 0, 0, "ref"], ["c.png", 1, 0, 0, "ref"], ["c.png", 1, 0, 0, "query"]])
    code, _, err = _run(["photos", str(m)], capsys)
    assert code == 2 and "line 2" in err and "too small" in err


def test_mirrored_panoramas_are_flipped_back_and_read_as_they_are_lose_the_places(tmp_path, capsys):
    """Panoramas whose columns run counter-clockwise (left to right a turn to the left, as some unwrapping tools
    write them): read as they are, two photographs' azimuths disagree by twice the turn between them and the
    places are lost; with --mirrored they are flipped back first and recognised as the panoramas as rendered."""
    manifest, truth = _shoot(tmp_path, develop=lambda img: np.ascontiguousarray(img[:, ::-1]))
    code, out, _ = _run(["photos", str(manifest), "--json", "--no-orb"], capsys)
    assert code == 0
    as_they_are = json.loads(out)["summary"]
    # so few at RT, the check reads them flipped too, and says what that gives
    assert json.loads(out)["mirror_hint"] == {"at_rt_as_given": as_they_are["at_rt"], "at_rt_flipped": 1.0}
    code, out, _ = _run(["photos", str(manifest), "--no-orb"], capsys)
    assert "Try --mirrored" in out and "read flipped left to right, 100% of the queries are at RT" in out
    code, out, _ = _run(["photos", str(manifest), "--json", "--no-orb", "--mirrored"], capsys)
    assert code == 0
    flipped = json.loads(out)
    assert "mirror_hint" not in flipped
    assert flipped["summary"]["right"] >= 5 / 6 and flipped["summary"]["at_rt"] >= 5 / 6
    assert {r["file"]: r["nearest_ref"] for r in flipped["rows"]} == truth
    assert as_they_are["at_rt"] <= 2 / 6 < flipped["summary"]["at_rt"]


def test_mirrored_circular_frames_are_unwrapped_then_flipped(tmp_path, capsys):
    manifest, _ = _shoot(tmp_path, frames=True, develop=lambda img: np.ascontiguousarray(img[:, ::-1]))
    code, out, _ = _run(["photos", str(manifest), "--json", "--no-orb", "--frames"], capsys)
    assert code == 0
    as_they_are = json.loads(out)["summary"]
    code, out, _ = _run(["photos", str(manifest), "--json", "--no-orb", "--frames", "--mirrored"], capsys)
    assert code == 0
    flipped = json.loads(out)["summary"]
    assert flipped["right"] >= 5 / 6 and flipped["at_rt"] >= 5 / 6
    assert as_they_are["at_rt"] <= 2 / 6
