"""Cameras: solving one from clicked 2D-3D pairs, and converting to and from Blender's.

Convention: x_cam = R X + t, +z forward, y down, pixels measured from the image's
top-left corner (OpenCV / COLMAP); K = [[f, 0, cx], [0, f, cy], [0, 0, 1]].
"""

from dataclasses import dataclass

import numpy as np
from scipy.linalg import rq
from scipy.optimize import least_squares

from .arap import rotation_matrices, rotation_vectors
from .dependencies import why_missing
from .errors import EStopError

# Blender cameras look down their -z with +y up: flip y and z to get the computer-vision camera.
_FLIP = np.diag([1.0, -1.0, -1.0])


@dataclass
class CameraSolution:
    K: np.ndarray  # (3, 3)
    R: np.ndarray  # (3, 3), x_cam = R X + t
    t: np.ndarray  # (3,)
    rms_px: float
    errors_px: np.ndarray  # (n,) reprojection error of each pair

    @property
    def focal_px(self):
        return float(self.K[0, 0])

    @property
    def center(self):
        """The camera's position in the world."""
        return -self.R.T @ self.t


def project(K, R, t, points_3d):
    """Pixels (n, 2) of world points (n, 3)."""
    x = np.asarray(points_3d, dtype=np.float64) @ np.asarray(R).T + np.asarray(t)
    uv = x @ np.asarray(K).T
    return uv[:, :2] / uv[:, 2:3]


def solve_camera(points_2d, points_3d, image_size, focal_px=None):
    """Camera pose (and focal length, when ``focal_px`` is None) from at least 6 pairs.

    Square pixels and the principal point at the image centre are assumed. A
    known focal length goes to pycolmap's robust absolute pose (P3P in RANSAC,
    then refinement); an unknown one starts from a normalised DLT, refined by
    Levenberg-Marquardt on the reprojection error.
    """
    x = np.asarray(points_2d, dtype=np.float64).reshape(-1, 2)
    X = np.asarray(points_3d, dtype=np.float64).reshape(-1, 3)
    if len(x) != len(X):
        raise EStopError(f"{len(x)} image points but {len(X)} mesh points: each click needs its vertex.")
    if len(x) < 6:
        raise EStopError(f"Solving a camera needs at least 6 point pairs; there are {len(x)}: click more.")
    if not (np.isfinite(x).all() and np.isfinite(X).all()):
        raise EStopError("Some point pairs are not finite numbers: pick them again.")
    width, height = (float(v) for v in image_size)
    _check_spread(x, X, focal_px is None)
    cx, cy = width / 2.0, height / 2.0
    if focal_px is None:
        f, R, t = _free_focal_pose(x, X, cx, cy, width, height)
    else:
        f = float(focal_px)
        R, t = _pnp(x, X, f, cx, cy, width, height)
        params = _refine(x, X, cx, cy, np.r_[rotation_vectors(R[None])[0], t], free_focal=False, focal=f)
        R, t = rotation_matrices(params[None, 0:3])[0], params[3:6]
    if not f > 0:
        raise EStopError("The pairs give no valid camera (negative focal length): check that they match.")
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    depth = X @ R[2] + t[2]
    if (depth <= 0).any():
        raise EStopError(f"{int((depth <= 0).sum())} of the points would be behind the solved camera: "
                         "some pairs do not match, pick them again.")
    errors = np.linalg.norm(project(K, R, t, X) - x, axis=1)
    return CameraSolution(K, R, t, float(np.sqrt(np.mean(errors ** 2))), errors)


def _free_focal_pose(x, X, cx, cy, width, height):
    """Focal length and pose refined from several starts, the one that fits best kept: the DLT's,
    and a robust pose at focal lengths from a wide angle to a long lens. With ten clicks on a
    mesh a little off the clicked points, the DLT alone starts Levenberg-Marquardt in the wrong
    basin about once in thirty (points behind the camera, or tens of pixels off)."""
    starts = []
    try:
        starts.append(_dlt(x, X, cx, cy))
    except (np.linalg.LinAlgError, ValueError):
        pass
    for focal in max(width, height) * np.geomspace(0.5, 8.0, 9):
        try:
            starts.append((focal, *_pnp(x, X, focal, cx, cy, width, height)))
        except EStopError:
            continue
    best, best_cost = None, np.inf
    for f, R, t in starts:
        params = _refine(x, X, cx, cy, np.r_[f, rotation_vectors(R[None])[0], t], free_focal=True)
        f, R, t = params[0], rotation_matrices(params[None, 1:4])[0], params[4:7]
        if not (f > 0 and (X @ R[2] + t[2] > 0).all()):
            continue
        K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
        cost = np.sum((project(K, R, t, X) - x) ** 2)
        if cost < best_cost:
            best, best_cost = (f, R, t), cost
    if best is None:
        raise EStopError("The pairs give no valid camera (the points land behind it, or the focal length comes "
                         "out negative): check that they match.")
    return best


def _check_spread(x, X, free_focal):
    s3 = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    s2 = np.linalg.svd(x - x.mean(axis=0), compute_uv=False)
    if s3[0] == 0 or s3[1] < 0.02 * s3[0] or s2[0] == 0 or s2[1] < 0.02 * s2[0]:
        raise EStopError("The points lie nearly on one line: spread the pairs over the character.")
    if free_focal and s3[2] < 0.02 * s3[0]:
        raise EStopError("With the focal length unknown the mesh points must not lie in one plane: "
                         "add points off that plane, or give the focal length.")


def _normaliser(points):
    centre = points.mean(axis=0)
    scale = np.sqrt(points.shape[1]) / np.mean(np.linalg.norm(points - centre, axis=1))
    T = np.eye(points.shape[1] + 1)
    T[:-1, :-1] *= scale
    T[:-1, -1] = -scale * centre
    return T


def _dlt(x, X, cx, cy):
    """Hartley-normalised direct linear transform, decomposed into focal length and pose."""
    Tx, TX = _normaliser(x), _normaliser(X)
    xn = (np.c_[x, np.ones(len(x))] @ Tx.T)
    Xn = (np.c_[X, np.ones(len(X))] @ TX.T)
    zero = np.zeros_like(Xn)
    A = np.vstack([np.hstack([Xn, zero, -xn[:, :1] * Xn]), np.hstack([zero, Xn, -xn[:, 1:2] * Xn])])
    P = np.linalg.inv(Tx) @ np.linalg.svd(A)[2][-1].reshape(3, 4) @ TX
    if np.count_nonzero(np.c_[X, np.ones(len(X))] @ P[2] > 0) < len(X) / 2:
        P = -P  # the sign that puts the points in front of the camera
    K, R = rq(P[:, :3])
    signs = np.diag(np.sign(np.diag(K)))
    K, R = K @ signs, signs @ R
    t = np.linalg.solve(K, P[:, 3])  # P = s K [R | t] for any scale s: t comes out unscaled
    K = K / K[2, 2]
    U, _, Vt = np.linalg.svd(R)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    f = 0.5 * (K[0, 0] + K[1, 1])
    # The DLT's principal point is free; move the translation so the fixed centre fits best.
    t = t + np.array([(K[0, 2] - cx) / f, (K[1, 2] - cy) / f, 0.0]) * (X @ R[2] + t[2]).mean()
    return f, R, t


def _pnp(x, X, f, cx, cy, width, height):
    if why_missing("pycolmap"):
        return _pnp_without_pycolmap(x, X, f, cx, cy)
    import pycolmap

    camera = pycolmap.Camera(model="PINHOLE", width=int(round(width)), height=int(round(height)),
                             params=[f, f, cx, cy])
    options = pycolmap.AbsolutePoseEstimationOptions()
    options.ransac.random_seed = 0
    options.ransac.max_error = max(4.0, 0.01 * max(width, height))
    result = pycolmap.estimate_and_refine_absolute_pose(x, X, camera, options)
    if result is None:
        raise EStopError("No camera fits these pairs with this focal length: check the pairs and the focal length.")
    pose = result["cam_from_world"]
    return np.asarray(pose.rotation.matrix()), np.asarray(pose.translation)


def _pnp_without_pycolmap(x, X, f, cx, cy):
    """The DLT's pose, refined with the focal length held: no RANSAC, so it needs pairs that all match."""
    s3 = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    if s3[2] < 0.02 * s3[0]:
        raise EStopError(f"pycolmap could not be loaded ({why_missing('pycolmap')}), and without it the "
                         "mesh points must not lie in one plane: add points off that plane.")
    _, R, t = _dlt(x, X, cx, cy)
    params = _refine(x, X, cx, cy, np.r_[rotation_vectors(R[None])[0], t], free_focal=False, focal=f)
    return rotation_matrices(params[None, 0:3])[0], params[3:6]


def _refine(x, X, cx, cy, start, free_focal, focal=None):
    """Levenberg-Marquardt on the pixel reprojection error (the maximum-likelihood fit for pixel noise)."""

    def residuals(p):
        f, r, t = (p[0], p[1:4], p[4:7]) if free_focal else (focal, p[0:3], p[3:6])
        K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
        return (project(K, rotation_matrices(r[None])[0], t, X) - x).ravel()

    return least_squares(residuals, start, method="lm", x_scale="jac").x


@dataclass
class BlenderCamera:
    matrix_world: np.ndarray  # (4, 4) camera to world, Blender's camera axes (-z forward, +y up)
    lens: float  # mm
    sensor_width: float  # mm, with sensor_fit 'HORIZONTAL'
    shift_x: float  # fractions of the image width
    shift_y: float
    width: int  # render resolution
    height: int


def blender_camera(K, R, t, width, height, sensor_width=36.0):
    """The Blender camera (pose, lens, sensor, shift, resolution) that sees what K [R | t] sees."""
    K, R, t = (np.asarray(a, dtype=np.float64) for a in (K, R, t))
    M = np.eye(4)
    M[:3, :3] = R.T @ _FLIP
    M[:3, 3] = -R.T @ t
    return BlenderCamera(M, K[0, 0] * sensor_width / width, sensor_width,
                         (width / 2.0 - K[0, 2]) / width, (K[1, 2] - height / 2.0) / width,
                         int(width), int(height))


def cv_camera(camera):
    """(K, R, t) of a ``BlenderCamera``: the inverse of ``blender_camera``."""
    f = camera.lens * camera.width / camera.sensor_width
    cx = camera.width / 2.0 - camera.shift_x * camera.width
    cy = camera.height / 2.0 + camera.shift_y * camera.width
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    M = np.asarray(camera.matrix_world, dtype=np.float64)
    R = (M[:3, :3] @ _FLIP).T
    return K, R, -R @ M[:3, 3]


def read_middlebury_cameras(path):
    """Cameras of a Middlebury ``*_par.txt``: one dict per image with K, R, t (x_cam = R X + t) and path."""
    import os

    folder = os.path.dirname(os.path.abspath(path))
    name = os.path.basename(path)
    try:
        with open(path, encoding="utf-8") as f:
            lines = [line.split() for line in f if line.strip()]
    except OSError as error:
        raise EStopError(f"Cannot read cameras from '{path}': {error.strerror}.") from error
    except (UnicodeDecodeError, ValueError):
        raise EStopError(f"'{name}' is not a text file: choose the Middlebury _par.txt calibration.") from None
    if not lines or len(lines[0]) != 1 or not lines[0][0].isdigit():
        raise EStopError(f"'{name}' does not start with the number of cameras: is it a Middlebury _par.txt file?")
    cameras = []
    for number, fields in enumerate(lines[1:], start=2):
        if len(fields) != 22:
            raise EStopError(f"'{name}' line {number} has {len(fields)} fields, not 22 "
                             "(image name, K row by row, R row by row, t): is it a Middlebury _par.txt file?")
        try:
            values = np.array(fields[1:], dtype=np.float64)
        except ValueError:
            raise EStopError(f"'{name}' line {number} holds something other than numbers after the image name.") from None
        K, R, t = values[:9].reshape(3, 3), values[9:18].reshape(3, 3), values[18:21]
        problem = _calibration_problem(K, R, t)
        if problem:
            raise EStopError(f"'{name}' line {number} ({fields[0]}): {problem}. Export the calibration again.")
        cameras.append({"K": K, "R": R, "t": t, "path": os.path.join(folder, fields[0])})
    if int(lines[0][0]) != len(cameras):
        raise EStopError(f"'{name}' announces {lines[0][0]} cameras but lists {len(cameras)}.")
    return cameras


def _calibration_problem(K, R, t):
    """What is wrong with one camera of a calibration, or None."""
    if not (np.isfinite(K).all() and np.isfinite(R).all() and np.isfinite(t).all()):
        return "it holds NaN or infinite values"
    if not (K[0, 0] > 0 and K[1, 1] > 0) or abs(K[2, 2] - 1) > 1e-6 or np.abs(K[2, :2]).max() > 1e-6:
        return "its K is no camera matrix (positive focal lengths, last row 0 0 1)"
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-3 or np.linalg.det(R) < 0:
        return "its R is not a rotation"
    return None


def ring_up_axis(centres, ups):
    """The up axis of a ring (or turntable) of cameras: the normal of the plane through their
    centres, on the side their own up directions lean to."""
    C = np.asarray(centres, dtype=np.float64)
    if len(C) < 3:
        raise EStopError("Finding the up axis needs a ring of at least 3 cameras.")
    _, s, Vt = np.linalg.svd(C - C.mean(axis=0))
    if s[1] < 1e-9 * max(s[0], 1e-300):
        raise EStopError("The cameras stand on one line: there is no ring to take the up axis from.")
    normal = Vt[2]
    return normal if normal @ np.asarray(ups, dtype=np.float64).sum(axis=0) >= 0 else -normal


def rotation_onto_z(axis):
    """The smallest rotation taking the unit vector ``axis`` onto +Z."""
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    v = np.cross(a, [0.0, 0.0, 1.0])
    s, c = np.linalg.norm(v), a[2]
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return rotation_matrices([v / s * np.arctan2(s, c)])[0]


def frame_pixel(click, frame_corners, image_size):
    """Pixel (from the top-left corner) of a click inside a camera frame drawn on screen.

    ``frame_corners`` are the frame's four screen corners in Blender's
    ``view_frame`` order (top right, bottom right, bottom left, top left), screen
    y up. Returns None for a click outside the frame.
    """
    corners = np.asarray(frame_corners, dtype=np.float64)
    left, right = corners[:, 0].min(), corners[:, 0].max()
    bottom, top = corners[:, 1].min(), corners[:, 1].max()
    x, y = click
    if not (left <= x <= right and bottom <= y <= top) or right == left or top == bottom:
        return None
    width, height = image_size
    return (x - left) / (right - left) * width, (top - y) / (top - bottom) * height
