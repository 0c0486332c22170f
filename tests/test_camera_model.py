"""The panoramic camera model, checked against the world's geometry and itself."""

import math

import numpy as np
import pytest

from sim_backend.camera import MirrorGeometry, PanoramicCamera, unwrap
from sim_backend.world import World

G = MirrorGeometry()


def posts_only(name):
    """The preset with zero-height walls: walls still hide landmarks, but only posts rise above the horizon."""
    d = World.load(name).to_dict()
    d["wall_height"] = 0.0
    return World.from_dict(d)


def runs(mask):
    """Centres (in columns, circular) of the runs of True in a 1-D mask."""
    idx = np.nonzero(mask)[0]
    if not len(idx):
        return []
    if mask.all():
        return [0.0]
    start = np.nonzero(~mask)[0][0]  # rotate so that no run wraps around
    m = np.roll(mask, -start)
    edges = np.diff(np.concatenate([[0], m.astype(int), [0]]))
    lo, hi = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    return [((a + b - 1) / 2 + start) % len(mask) for a, b in zip(lo, hi, strict=True)]


@pytest.mark.parametrize("name,pose", [("one-room", (1.3, 2.2, 0.7)), ("two-rooms", (3.2, 2.0, -2.5)),
                                       ("four-rooms", (2.0, 2.0, 2.0))])
def test_landmarks_appear_at_the_azimuth_geometry_predicts(name, pose):
    w = posts_only(name)
    cam = PanoramicCamera(w, noise_sd=0, style="flat")  # flat: any pixel that is not ceiling is a post
    pano = cam.panorama(*pose)
    row = int(np.argmin(np.abs(G.elevations() - math.radians(4.0))))  # just above the horizon
    found = runs(pano[row] != pano[0, 0])  # anything but ceiling is a post
    vis, bearing, dist = w.landmark_view(np.array([pose[:2]]))
    predicted = np.degrees(np.mod(pose[2] - bearing[0, vis[0]], 2 * np.pi))  # clockwise from the front
    deg_per_col = 360.0 / G.pano_width
    found_deg = np.array(found) * deg_per_col
    assert len(found) >= 0.6 * vis[0].sum() > 0  # posts close together in bearing may merge
    for f in found_deg:
        err = np.abs((predicted - f + 180) % 360 - 180).min()
        assert err < 1.0, f"a post at {f:.2f} deg matches no visible landmark"
    # and nothing is drawn where a hidden landmark is
    hidden = np.degrees(np.mod(pose[2] - bearing[0, ~vis[0]], 2 * np.pi))
    for h in hidden:
        if np.abs((predicted - h + 180) % 360 - 180).min() > 3:
            col = int(round(h / deg_per_col)) % G.pano_width
            assert pano[row, col] == pano[0, 0]


@pytest.mark.parametrize("style,ratio", [("flat", 0.2), ("photo", 0.5)])
def test_panoramas_change_smoothly_with_pose(style, ratio):
    # photo: the textured floor right under the camera changes fast even for millimetres (as a real one)
    cam = PanoramicCamera(World.load("two-rooms"), noise_sd=0, style=style)
    x, y, th = 2.0, 2.0, 0.3
    base = cam.panorama(x, y, th).astype(float)
    diff = [np.abs(cam.panorama(x + d, y, th).astype(float) - base).mean() for d in (0.005, 0.02, 0.1, 0.4)]
    assert diff == sorted(diff) and diff[0] < ratio * diff[-1]


def test_rotation_shifts_the_panorama_by_whole_columns():
    cam = PanoramicCamera(World.load("one-room"), noise_sd=0)
    k = 125
    a = cam.panorama(1.5, 2.5, 0.4)
    b = cam.panorama(1.5, 2.5, 0.4 + 2 * math.pi * k / G.pano_width)  # turned left: scene moves right
    assert (np.roll(a, k, axis=1) == b).mean() > 0.995


def test_a_person_beside_the_robot_looks_the_same_when_the_robot_turns():
    # the person stands at one world azimuth; a robot turning in place sees the same person, turned with the
    # rest of the scene (its texture once stayed with the camera's columns: a new pattern at every heading)
    cam = PanoramicCamera(World.load("one-room"), noise_sd=0)
    person = (1.0, math.radians(20.0))
    k = 125
    a = cam.panorama(1.5, 2.5, 0.4, occluder=person)
    b = cam.panorama(1.5, 2.5, 0.4 + 2 * math.pi * k / G.pano_width, occluder=person)
    hidden = np.roll(a != cam.panorama(1.5, 2.5, 0.4), k, axis=1)  # where the person is, turned
    assert hidden.mean() > 0.05
    assert (np.roll(a, k, axis=1) == b)[hidden].mean() > 0.995


def test_circular_image_and_unwrap_agree():
    cam = PanoramicCamera(World.load("one-room"), noise_sd=0)
    img = cam.render(2.0, 2.0, 0.0)
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert (img[240, 320] == 0).all()  # the mirror's blind centre
    rows, cols = np.mgrid[0 : G.pano_height, 0 : G.pano_width]
    smooth = (128 + 60 * np.sin(cols * 2 * np.pi / G.pano_width * 3) + 0.3 * rows).astype(np.uint8)
    back = unwrap(cam.wrap(smooth))
    assert np.abs(back[2:-2, 2:-2].astype(int) - smooth[2:-2, 2:-2]).mean() < 1.5


def test_photo_style_shows_real_textures_lit_and_exposed():
    w = World.load("one-room")
    plain = PanoramicCamera(w, noise_sd=0, style="flat").panorama(2.0, 2.0, 0.0)
    cam = PanoramicCamera(w, noise_sd=0, flicker=0.0)
    photo = cam.panorama(2.0, 2.0, 0.0)
    # textured: many more distinct grey levels along a row through the walls than stripes give
    row = int(np.argmin(np.abs(G.elevations())))
    assert len(np.unique(photo[row])) > 5 * len(np.unique(plain[row]))
    darker = PanoramicCamera(w, noise_sd=0, flicker=0.0, gain=0.7).panorama(2.0, 2.0, 0.0)
    assert darker.mean() == pytest.approx(0.7 * photo.mean(), rel=0.02)
    hidden = cam.panorama(2.0, 2.0, 0.0, occluder=(0.0, 0.3))  # a person due east of the robot
    assert (hidden != photo).mean() > 0.05


def test_rendering_is_deterministic_for_a_seed():
    w = World.load("one-room")
    a, b, c = (PanoramicCamera(w, seed=s).render(1.0, 1.0, 0.2, frame=3) for s in (5, 5, 6))
    assert (a == b).all() and not (a == c).all()


def test_a_sub_pixel_turn_changes_the_image_by_a_fraction():
    # a real pixel integrates the light over its area: turned by half a column, it reads about the mean of
    # its two neighbours' views. Nearest-texel sampling and hard edges made every pixel jump to one or the
    # other (the ratio below was 0.49; a vision stage judged on such frames lost focal points to turns
    # that a real camera would not lose them to)
    cam = PanoramicCamera(World.load("one-room"), noise_sd=0, flicker=0.0)
    col = 2 * math.pi / G.pano_width
    ratios = []
    for x, y, th in [(1.5, 2.5, 0.4), (2.2, 1.1, -2.0), (0.8, 3.0, 1.0)]:
        a, b, half = (cam.scene(x, y, th + f * col) for f in (0.0, 1.0, 0.5))
        ratios.append(np.abs(half - (a + b) / 2).mean() / np.abs(b - a).mean())
    assert np.mean(ratios) < 0.4


def test_the_circle_integrates_what_its_pixels_cover():
    # towards the mirror's centre a camera pixel spans several panorama columns: fine detail there is
    # averaged (as a real sensor does), not aliased into the circular image
    cam = PanoramicCamera(World.load("one-room"), noise_sd=0, flicker=0.0)
    cols = np.arange(G.pano_width)
    stripes = np.broadcast_to(np.where(cols % 2 == 0, 60.0, 200.0).astype(np.float32), (G.pano_height, G.pano_width))
    seen = cam.footprint(stripes)
    assert np.allclose(seen[0], stripes[0])  # the outer rows: a camera pixel is a column
    inner = seen[-5:]
    assert np.abs(inner - 130.0).max() < 10.0  # the inner rows: 1-column stripes averaged away
    assert seen.mean() == pytest.approx(stripes.mean(), rel=1e-3)  # nothing is lost or added


def test_texture_samples_on_a_grid_equal_the_same_samples_one_by_one():
    """The scene samples whole (row, column) grids with their own remap maps; any other shape goes through
    rows of 1,024 samples. A texel's value must not depend on which path or where in the grid it is."""
    from sim_backend import textures

    rng = np.random.default_rng(7)
    u = rng.uniform(-3000, 3000, (37, 211)).astype(np.float32)
    v = rng.uniform(-3000, 3000, (37, 211)).astype(np.float32)
    level = rng.integers(0, textures.LEVELS, (37, 1))
    photo = rng.integers(0, len(textures.PHOTOS), (1, 211))
    grid = textures.sample(photo, level, u, v)
    flat = textures.sample(np.broadcast_to(photo, u.shape).ravel(), np.broadcast_to(level, u.shape).ravel(),
                           u.ravel(), v.ravel())
    assert grid.shape == u.shape and grid.dtype == np.uint8
    assert np.array_equal(grid.ravel(), flat)
    assert grid.std() > 5  # textured, not a constant


def test_a_frame_taken_while_turning_is_the_mean_of_the_views_passed():
    # motion blur: over the exposure the panorama slides along its columns by the angle turned; the frame
    # must be the mean of the scenes seen at those headings (rendered here one by one), not the still view
    w = World.load("one-room")
    cam = PanoramicCamera(w, exposure_s=0.02)
    x, y, th = 1.4, 2.3, 0.6
    still = cam.scene(x, y, th)
    for rate in (0.6, 2.5):  # rad/s: 2.9 and 11.9 columns in 20 ms
        turned = rate * cam.exposure_s
        heads = th + ((np.arange(64) + 0.5) / 64 - 0.5) * turned
        passed = np.mean([cam.scene(x, y, h) for h in heads], axis=0)
        blurred = cam.motion_blur(still, rate)
        assert blurred.shape == still.shape and blurred.dtype == still.dtype
        assert np.abs(blurred - passed).mean() < 0.25 * np.abs(still - passed).mean()
        assert blurred.mean() == pytest.approx(still.mean(), rel=1e-4)  # light is spread, not lost
    assert cam.motion_blur(still, -2.5) == pytest.approx(cam.motion_blur(still, 2.5))  # either way round
    assert cam.motion_blur(still, 0.1) is still  # under a column in the exposure: the still view
    sharp = PanoramicCamera(w)  # no exposure time given: a turning robot's frames are still ones
    assert np.array_equal(sharp.render(x, y, th, frame=2, turn_rate=2.5), sharp.render(x, y, th, frame=2))
    assert not np.array_equal(cam.render(x, y, th, frame=2, turn_rate=2.5), cam.render(x, y, th, frame=2))
    with pytest.raises(ValueError, match="exposure_s"):
        PanoramicCamera(w, exposure_s=-0.01)


def test_what_turns_with_the_robot_is_not_smeared_by_its_turn():
    # the mirror's supports keep their place in the panorama as the robot turns: only the world slides past
    # during the exposure (a person beside the robot is in the world: it slides past too)
    from sim_backend.camera import STRUT_WIDTH_DEG

    w = World.load("one-room")
    cam = PanoramicCamera(w, exposure_s=0.03, struts=(90.0,))
    x, y, th = 1.4, 2.3, 0.6
    still, turning = cam.scene(x, y, th), cam.scene(x, y, th, turn_rate=2.0)  # 14 columns in 30 ms
    centre = int(90.0 / 360.0 * G.pano_width)
    half = int(STRUT_WIDTH_DEG / 360.0 * G.pano_width / 2) - 1
    strut = slice(centre - half, centre + half + 1)
    assert np.array_equal(turning[:, strut], still[:, strut])
    world = slice(centre + 100, centre + 400)
    assert np.abs(np.diff(turning[:, world], axis=1)).mean() < 0.7 * np.abs(np.diff(still[:, world], axis=1)).mean()
    person = (th - math.pi, math.radians(20.0))  # behind the robot: the panorama's middle column
    still, turning = cam.scene(x, y, th, occluder=person), cam.scene(x, y, th, occluder=person, turn_rate=2.0)
    inside = slice(G.pano_width // 2 - 30, G.pano_width // 2 + 30)
    assert np.abs(np.diff(turning[:, inside], axis=1)).mean() < 0.7 * np.abs(np.diff(still[:, inside], axis=1)).mean()
