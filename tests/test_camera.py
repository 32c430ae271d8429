import numpy as np
import pytest

from camera_cases import HEIGHT, WIDTH, look_at, median_errors, random_case
from core.camera import BlenderCamera, blender_camera, cv_camera, project, solve_camera
from core.errors import EStopError


def test_known_focal_length_8_points():
    """0.5 px click noise; measured medians: 0.10 degrees, 0.18 % of the distance."""
    _, rotation, position = median_errors(8, known_focal=True)
    assert rotation <= 0.15 and position <= 0.003


def test_unknown_focal_length_12_points():
    """Measured medians: focal 0.36 %, 0.09 degrees, 0.35 % of the distance."""
    focal, rotation, position = median_errors(12, known_focal=False)
    assert focal <= 0.006 and rotation <= 0.2 and position <= 0.005


def test_exact_clicks_give_the_exact_camera():
    x, X, K, R, t = random_case(np.random.default_rng(7), 10, noise_px=0.0)
    for focal in (None, K[0, 0]):
        solution = solve_camera(x, X, (WIDTH, HEIGHT), focal)
        assert solution.rms_px < 1e-6 and np.allclose(solution.R, R, atol=1e-8) and np.allclose(solution.t, t)


def test_ten_clicks_on_a_mesh_a_little_off_always_give_the_camera():
    """The demo's shot camera, ten clicks on the figure's extremities, each clicked vertex up to a
    few mm off the point clicked (a coarse scan): the DLT alone started the fit in the wrong basin in
    11 of these 100 trials (points behind the camera, or 40 px off) and the alignment failed."""
    from core.landmarks import farthest_points
    from core.meshcheck import bounding_box_diagonal
    from core.procedural import figure_poses
    from core.turntable import look_at_camera

    (V,), _, _ = figure_poses("biped", "dark_paint", 0)
    clicked = V[farthest_points(V, 16, start=np.argmax(V[:, 2]))[:10]]
    film = look_at_camera((-2.2, -4.6, 1.55), (0.0, 0.0, 0.85), 1.6 * 320, 320, 240)
    pixels = project(film["K"], film["R"], film["t"], clicked)
    rng = np.random.default_rng(0)
    rms = [solve_camera(pixels + rng.normal(scale=0.5, size=pixels.shape),
                        clicked + rng.normal(scale=0.01 * bounding_box_diagonal(V), size=clicked.shape),
                        (320, 240)).rms_px for _ in range(100)]
    print(f"RMS over 100 trials: median {np.median(rms):.2f} px, worst {np.max(rms):.2f} px")
    assert np.max(rms) < 3 * np.median(rms)  # measured 2.6 px median, 4.2 px worst


def test_bad_pairs_say_what_to_do():
    x, X, K, R, t = random_case(np.random.default_rng(1), 12)
    with pytest.raises(EStopError, match="at least 6 point pairs; there are 5"):
        solve_camera(x[:5], X[:5], (WIDTH, HEIGHT))
    with pytest.raises(EStopError, match="each click needs its vertex"):
        solve_camera(x, X[:-1], (WIDTH, HEIGHT))
    line = np.outer(np.linspace(0, 1, 8), [1.0, 2.0, 0.5])
    with pytest.raises(EStopError, match="one line"):
        solve_camera(project(K, R, t, line), line, (WIDTH, HEIGHT), K[0, 0])
    flat = X.copy()
    flat[:, 2] = 0.3
    with pytest.raises(EStopError, match="must not lie in one plane"):
        solve_camera(project(K, R, t, flat), flat, (WIDTH, HEIGHT))
    # three points moved to the far side of the camera, on their own rays: same pixels, behind it
    behind = X.copy()
    centre = -R.T @ t
    behind[:3] = centre - 0.5 * (X[:3] - centre)
    with pytest.raises(EStopError, match="3 of the points would be behind the solved camera"):
        solve_camera(project(K, R, t, X), behind, (WIDTH, HEIGHT), K[0, 0])


def test_blender_camera_round_trip():
    K = np.array([[1100.0, 0, 600.0], [0, 1100.0, 500.0], [0, 0, 1]])
    R, t = look_at(np.array([3.0, -4.0, 2.0]), np.zeros(3))
    camera = blender_camera(K, R, t, 1280, 960)
    assert isinstance(camera, BlenderCamera) and camera.lens == pytest.approx(1100 * 36 / 1280)
    K2, R2, t2 = cv_camera(camera)
    assert np.allclose(K2, K) and np.allclose(R2, R) and np.allclose(t2, t)


def test_ring_up_axis_and_rotation_onto_z():
    from core.camera import ring_up_axis, rotation_onto_z

    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    tilt = rotation_onto_z([0.3, -0.2, 0.9]).T  # a ring whose axis leans
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(12)], axis=1) @ tilt.T + [1.0, 2.0, 3.0]
    up = tilt @ [0.0, 0.0, 1.0]
    axis = ring_up_axis(ring, np.tile(up, (12, 1)))
    assert np.allclose(axis, up) and np.allclose(ring_up_axis(ring, np.tile(-up, (12, 1))), -up)
    for a in (axis, [0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0]):
        R = rotation_onto_z(a)
        assert np.allclose(R @ (np.asarray(a) / np.linalg.norm(a)), [0, 0, 1]) and np.isclose(np.linalg.det(R), 1)
    with pytest.raises(EStopError, match="one line"):
        ring_up_axis(np.outer(np.arange(5.0), [1, 1, 0]), np.ones((5, 3)))


def test_frame_pixel_of_a_click():
    from core.camera import frame_pixel

    corners = [(300, 400), (300, 100), (100, 100), (100, 400)]  # a 200 x 300 frame on screen
    assert frame_pixel((100, 400), corners, (640, 960)) == (0.0, 0.0)
    assert frame_pixel((200, 250), corners, (640, 960)) == (320.0, 480.0)
    assert frame_pixel((50, 250), corners, (640, 960)) is None
