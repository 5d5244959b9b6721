"""The fighting-game camera over every frame of the showcase match: perpendicular to the line between the fighters
(within 10 degrees), both fighters' bounding boxes on screen with a margin, fighter 1 on the left at each round's
start, zooming with their distance."""

import numpy as np
import pytest

from fightdemo.app.record import follow_camera, opening_camera
from fightdemo.app.session import Session
from fightdemo.game.models import load_models
from fightdemo.game.rules import load_rules
from fightdemo.input.script import ScriptInput
from fightdemo.render.camera import Camera, box_corners, fight_camera, fighter_boxes, in_view, view_angle_error

ASPECT = 16 / 9


def test_fight_camera_snaps_side_on_with_fighter_1_left_and_zooms_with_distance():
    boxes = lambda a, b: fighter_boxes([np.array([a, a + (0, 1.7, 0)]), np.array([b, b + (0, 1.7, 0)])])  # noqa: E731
    for a, b in [((0, 0, 0), (0, 0, 2.5)), ((1, 0, 1), (-2, 0, 3)), ((0, 0, 0), (3, 0, -1))]:
        a, b = np.array(a, float), np.array(b, float)
        cam = fight_camera(Camera(yaw=2.0), np.stack([a, b]), boxes(a, b), ASPECT, dt=None)
        assert view_angle_error(cam, a, b) < 1e-9
        ndc = in_view(cam, np.stack([a, b]), ASPECT)
        assert ndc[0, 0] < ndc[1, 0]  # fighter 1 on the left
    near = fight_camera(Camera(), np.array([[0, 0, 0], [0, 0, 1.0]]), boxes(np.zeros(3), np.array([0, 0, 1.0])), ASPECT)
    far_b = np.array([0, 0, 6.0])
    far = fight_camera(Camera(), np.array([np.zeros(3), far_b]), boxes(np.zeros(3), far_b), ASPECT)
    assert far.distance > near.distance + 2.0


def test_fight_camera_lags_at_most_its_bound_when_the_fighters_turn_fast():
    cam = fight_camera(Camera(), np.array([[0, 0, 0], [0, 0, 2.0]]), np.zeros((2, 2, 3)), ASPECT)
    for t in range(30):  # the line spins round at 3 rad/s
        ang = 0.1 * (t + 1)
        b = np.array([2 * np.sin(ang), 0, 2 * np.cos(ang)])
        pts = np.array([np.zeros(3), b])
        cam = fight_camera(cam, pts, fighter_boxes([pts[:1], pts[1:]]), ASPECT, dt=1 / 30)
        assert view_angle_error(cam, np.zeros(3), b) <= np.radians(7.0) + 1e-9


@pytest.fixture(scope="module")
def showcase_cameras():
    """Every step of the showcase match (as ``fightdemo record`` plays it) with its camera and poses."""
    models = load_models(threads=1)
    src = ScriptInput("assets/scripts/showcase.toml")
    session = Session.start(models, 2, 0, rules=load_rules())
    cam = follow_camera(opening_camera(session.fighters), session.current, ASPECT, dt=None)
    rows = [(cam, session.current, True)]
    for frame in range(src.frames):
        session.advance([src.command(k + 1, frame) for k in range(2)])
        if session.restarted:
            cam = follow_camera(cam, session.current, ASPECT, dt=None)
        cam = follow_camera(cam, session.current, ASPECT, dt=1 / 30)
        rows.append((cam, session.current, session.restarted))
    return rows


def test_showcase_camera_every_frame(showcase_cameras):
    worst_angle, worst_ndc = 0.0, 0.0
    for cam, poses, restarted in showcase_cameras:
        a, b = (np.asarray(p.positions[0], float) * (1, 0, 1) for p in poses)
        if np.hypot(*(b - a)[[0, 2]]) >= 0.2:
            worst_angle = max(worst_angle, view_angle_error(cam, a, b))
        corners = box_corners(fighter_boxes([np.asarray(p.positions, float) for p in poses]))
        worst_ndc = max(worst_ndc, float(np.abs(in_view(cam, corners, ASPECT)).max()))
        if restarted:
            ndc = in_view(cam, np.stack([a, b]), ASPECT)
            assert ndc[0, 0] < ndc[1, 0], "fighter 1 starts a round on the left"
    assert np.degrees(worst_angle) <= 10.0
    assert worst_ndc <= 0.95, "both fighters fully on screen with a margin"
    assert len(showcase_cameras) == 901
