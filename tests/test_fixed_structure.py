"""What the camera sees of the robot itself (robotd/model/fixed_structure.py): found while the world turns round
the robot, never on the world, and no focal points taken on it."""

import math

import numpy as np
import pytest

from robotd.model.fixed_structure import FixedStructure
from robotd.model.params import VisionParams
from robotd.model.vision import LandmarkVision
from robotd.recognition import Perturbation, strut_bearings
from sim_backend.camera import PanoramicCamera
from sim_backend.world import World

W = 1500
STRUTS = strut_bearings(3)


def strut_offset(cols: np.ndarray) -> np.ndarray:
    """Columns from the nearest support's centre."""
    return np.min([np.abs(np.mod(cols - b / 360 * W + W / 2, W) - W / 2) for b in STRUTS], axis=0)


def wander(vision: LandmarkVision, cam: PanoramicCamera, frames: int, seed: int = 3, learn: bool = True) -> None:
    """Frames at random free spots and headings, as a robot exploring (or a check's references) sees them."""
    world = cam.world
    free = world.free_cells(0.25)
    rng = np.random.default_rng(seed)
    for i in range(frames):
        x, y = free[rng.integers(len(free))]
        th = rng.uniform(-math.pi, math.pi)
        vision.process(cam.render(x, y, th, frame=i), math.degrees(th), learn=learn)


@pytest.fixture(scope="module")
def world():
    return World.load("one-room")


@pytest.fixture(scope="module")
def strutted(world):
    """A vision stage that has seen 45 frames of a camera with three mirror supports."""
    cam = PanoramicCamera(world, seed=5, struts=STRUTS)
    v = LandmarkVision()
    wander(v, cam, 45)
    return v, cam


def test_the_supports_are_found_and_nothing_else(strutted):
    v, _ = strutted
    assert v.fixed.ready()
    m = v.fixed.mask()
    off = strut_offset(np.arange(W))
    rows = slice(20, 160)  # where the supports stand out (in front of walls and ceiling; the floor is dark too)
    assert m[rows][:, off <= 1].mean() > 0.95  # each support's centre, in nearly every row
    assert m[20:220][:, off > 20].mean() < 0.002  # the world, turning round the robot, is not the robot


def test_no_focal_points_on_the_supports_once_found(strutted):
    v, cam = strutted
    rng = np.random.default_rng(11)
    free = cam.world.free_cells(0.25)
    near_with, near_without = 0, 0
    for i in range(12):
        x, y = free[rng.integers(len(free))]
        grad = v.gradient(v.unwrap(cam.render(x, y, rng.uniform(-3, 3), frame=100 + i)))
        near_without += int((strut_offset(v.focal_points(grad)[0]) < 5).sum())
        near_with += int((strut_offset(v.focal_points(grad, v.fixed.mask())[0]) < 5).sum())
    assert near_without > 0  # the supports' edges do give focal points
    assert near_with == 0


def test_a_world_without_supports_masks_nothing_in_the_view(world):
    v = LandmarkVision()
    wander(v, PanoramicCamera(world, seed=5), 45)
    assert v.fixed.ready()
    assert v.fixed.mask() is None  # (the mirror's rim, fixed all round the outer rows, moves across nothing)


def test_a_still_or_one_heading_robot_never_uses_a_mask(world):
    cam = PanoramicCamera(world, seed=5, struts=STRUTS)
    still = LandmarkVision()
    for i in range(40):
        still.process(cam.render(1.5, 1.5, 0.3, frame=i), 17.0)
    assert still.fixed.frames == 1 and still.fixed.mask() is None
    rocking = LandmarkVision()  # turning back and forth by 20 degrees: counted, but the headings do not spread
    for i in range(60):
        th = 0.3 + math.radians(20.0 * (i % 2))
        rocking.process(cam.render(1.5, 1.5, th, frame=i), math.degrees(th))
    assert rocking.fixed.frames == 60 and not rocking.fixed.ready() and rocking.fixed.mask() is None


def test_learning_off_counts_nothing(world):
    v = LandmarkVision()
    wander(v, PanoramicCamera(world, seed=5, struts=STRUTS), 10, learn=False)
    assert v.fixed.frames == 0


def test_the_count_is_saved_and_loaded(strutted):
    v, _ = strutted
    again = LandmarkVision()
    again.load_state({k: np.array(x) for k, x in v.state().items()})
    assert again.fixed.frames == v.fixed.frames and np.array_equal(again.fixed.mask(), v.fixed.mask())
    older = LandmarkVision()  # a model saved before: no counts, nothing masked yet
    older.load_state({k: x for k, x in v.state().items() if not k.startswith("fixed_")})
    assert older.fixed.frames == 0 and older.fixed.mask() is None and older.n == v.n
    bad = dict(v.state())
    bad["fixed_meta"] = np.array([3.0, 0.0, 0.0, np.nan])  # 3 frames, but pixels counted 45 times
    with pytest.raises(ValueError, match="counted .* times in 3 frames"):
        LandmarkVision().load_state(bad)


def test_memory_halves_and_parameters_are_checked():
    fs = FixedStructure(VisionParams(fixed_memory_frames=8, fixed_min_frames=4))
    grad = np.full((40, 60), 200, np.uint8)
    for i in range(9):
        assert fs.update(grad, 40.0 * i)
    assert fs.frames == 5 and int(fs.state()["counts"].max()) == 5  # halved at 8, then one more
    assert not fs.update(grad, float("nan")) and fs.frames == 5  # no heading: not counted, nothing poisoned
    with pytest.raises(ValueError, match="fixed_memory_frames"):
        FixedStructure(VisionParams(fixed_memory_frames=300))
    with pytest.raises(ValueError, match=r"vision.fixed_share = 0.0: must be in \(0, 1\]"):
        FixedStructure(VisionParams(fixed_share=0.0))  # (every pixel would be the robot's)
    with pytest.raises(ValueError, match="vision.fixed_max_resultant"):
        FixedStructure(VisionParams(fixed_max_resultant=1.5))


def test_the_camera_draws_its_supports_and_the_noise_option_names_them(world):
    pano = PanoramicCamera(world, noise_sd=0, struts=(90.0,)).panorama(1.5, 1.5, 0.0)
    plain = PanoramicCamera(world, noise_sd=0).panorama(1.5, 1.5, 0.0)
    assert (pano[:, 375] < 40).all() and not np.array_equal(pano[:, 375], plain[:, 375])
    assert np.array_equal(pano[:, :360], plain[:, :360])  # the rest of the view is untouched
    assert Perturbation.parse("struts=3").struts == 3
    with pytest.raises(Exception, match="whole number"):
        Perturbation.parse("struts=2.5")
