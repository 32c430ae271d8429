"""Photos of one key pose to a coloured, closed mesh, on the CPU.

1. Cameras: given, or solved by pycolmap (SIFT, matching, incremental mapping); on a turntable
   whose figure is too plain to match, from the equal steps and the silhouettes (core.turntable).
2. Silhouettes against the plain backdrop (colour distance to the border's colour).
3. A visual hull as a signed field on a voxel grid (sub-voxel: the silhouettes' distance
   transforms are sampled, not their masks). The clear backdrop carves from any view; a pixel
   nearly the figure's (a dim crevice on a black backdrop) only when more than one view in 12
   calls it outside, so more photos do not cut away what one photo's silhouette misses.
4. Depth maps by a vectorised plane sweep (windowed NCC), each pixel's depth range starting
   where its ray enters the hull, so only hollows the silhouettes cannot show are searched. A
   depth is kept only where the window has texture, one depth clearly beats every other, and
   another depth map agrees with it: on plain clay, where the shading alone matches at many
   depths, the hull stands.
5. Fusion: a truncated signed distance field over the hull's grid (views that see past a voxel
   carve it; distances along the hull's normal), never outside the hull; its zero level by
   marching cubes.
6. Surface: pymeshlab screened Poisson on that level's oriented points, trimmed by density,
   the largest component kept. 7. Colour from the best-facing photo that sees each vertex.

Every camera is a dict ``K`` (3x3), ``R`` (3x3), ``t`` (3,) with x_cam = R X + t (+z forward,
y down, pixels from the top-left corner), ``width``, ``height``, ``path``.
"""

import os
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from .colmap_dense import colmap_depth_maps, image_names, require_colmap_program, write_text_model
from .dependencies import require
from .errors import EStopError
from .photos import check_photos, read_photo, srgb_to_linear

MODES = ("FREE", "TURNTABLE", "CALIBRATED")


@dataclass
class ReconstructionOptions:
    mode: str = "FREE"                # FREE: poses solved from the photos; TURNTABLE: the same, matched
    photos_per_turn: int = 0          # along the turntable (0: one ring); CALIBRATED: cameras given
    silhouette_threshold: float = 0.12  # colour distance to the backdrop, 0..1
    hull_resolution: int = 160        # voxels along the longest side of the figure's box
    # share of the views whose doubtful silhouette pixels may call a hull point outside while it
    # stays (_hull_values), so a few photos that miss a dark crevice cannot cut it away; the clear
    # backdrop always carves (1/12 of all votes widened the booth biped's hull 0.21 -> 0.58 %). At
    # 1/12 the Middlebury temple lost IoU from 12 to 16 photos (0.942 -> 0.935: each shadowed part is
    # dim in several views); at 1/6 0.946 -> 0.944, the booth figures' hulls within 0.002 % Chamfer
    hull_dissent: float = 1 / 6
    remove_ground: bool = True        # cut the figure off the ground it stands on (ground_height)
    stereo: bool = True               # False: the visual hull alone
    # depth maps at 1/stereo_scale of the photo size; 0: a depth pixel about half a voxel wide
    # (stereo_pixel_scale)
    stereo_scale: int = 0
    depth_samples: int = 48
    hollow_depth: float = 0.15        # deepest hollow searched, as a fraction of the box diagonal
    neighbours: int = 4
    min_ncc: float = 0.8               # weaker matches are left to the hull
    min_margin: float = 0.1            # how much the best depth's score must beat any depth away from it
    min_texture: float = 0.01          # grey-level spread (0..1) a window needs to be matched at all
    min_agreeing: int = 2              # other depth maps that must agree with a depth (geometric consistency)
    poisson_depth: int = 9
    max_features: int = 8192
    workspace: str = ""               # where pycolmap's database goes; empty: a temporary folder
    colmap_binary: str = ""           # a CUDA build of the colmap program: its PatchMatch makes the depth maps


@dataclass
class Reconstruction:
    vertices: np.ndarray
    faces: np.ndarray
    vertex_colors: np.ndarray
    cameras: list
    registered: int
    total: int
    reprojection_error: float  # px, mean over the sparse points (triangulated with given cameras)
    warnings: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)


class _Steps:
    """Progress over the pipeline's steps, with cancel (``progress`` returns False to cancel)."""

    # shares of the time measured on 36 photos at 1024x768 (bench-recon)
    WEIGHTS = {"cameras": 0.3, "silhouettes": 0.04, "hull": 0.1, "ground": 0.03, "stereo": 0.48, "fusion": 0.02,
               "surface": 0.05, "colour": 0.01}

    def __init__(self, progress, stereo):
        self.progress = progress or (lambda fraction, message: True)
        self.done, self.timings, self._start = 0.0, {}, time.perf_counter()
        weights = dict(self.WEIGHTS)
        if not stereo:
            weights["stereo"] = weights["fusion"] = 0.0
        total = sum(weights.values())
        self.weights = {k: v / total for k, v in weights.items()}
        self.current = None

    def begin(self, name, message):
        self._finish()
        self.current, self._t = name, time.perf_counter()
        self.report(0.0, message)

    def poll(self, within=None, message=None):
        """Reports progress (the last one again when called without arguments); False once the
        caller asked to cancel."""
        if within is not None:
            self._within, self._message = min(max(within, 0.0), 1.0), message
        fraction = self.done + self.weights[self.current] * self._within
        elapsed = time.perf_counter() - self._start
        message = self._message
        if fraction > 0.05:  # the step weights are measured shares of the time
            message += f", about {max(elapsed * (1 - fraction) / fraction, 1.0):.0f} s left"
        return self.progress(fraction, message) is not False

    def report(self, within, message):
        if not self.poll(within, message):
            raise EStopError("Reconstruction cancelled.")

    def _finish(self):
        if self.current is not None:
            self.done += self.weights[self.current]
            self.timings[self.current] = time.perf_counter() - self._t

    def end(self):
        self._finish()
        self.current = None
        self.timings["total"] = time.perf_counter() - self._start


def reconstruct(image_paths, cameras=None, options=None, progress=None, masks=None):
    """A closed, coloured mesh of the figure in ``image_paths``; see the module's docstring.

    ``cameras``: one dict per photo (in that order) when they are known, or None to solve them
    from the photos. ``masks``: the figure's silhouette per photo (boolean arrays, or a matte
    pass's alpha: how much of each pixel the figure covers, 0..1) when known, instead of
    separating it from the backdrop.
    ``progress(fraction, message)`` returning False cancels (EStopError).
    """
    options = options or ReconstructionOptions()
    if options.mode not in MODES:
        raise EStopError(f"Unknown capture mode '{options.mode}': use one of {', '.join(MODES)}.")
    for library in ("pycolmap", "pymeshlab"):  # before minutes of work, not after
        require(library, "Reconstruction")
    if options.stereo and options.colmap_binary:
        require_colmap_program(options.colmap_binary)
    paths = [os.fspath(p) for p in image_paths]
    photos = check_photos(paths)
    steps = _Steps(progress, options.stereo)
    warnings = []
    mattes = {} if masks is None else {p: np.asarray(m) for p, m in zip(paths, masks)}
    known_masks = {p: m >= 0.5 if m.dtype.kind == "f" else m.astype(bool) for p, m in mattes.items()}
    given_masks = bool(known_masks)
    doubts = {}  # per photo, its silhouette's doubtful pixels (a given mask has none)

    steps.begin("cameras", "Solving cameras")
    if cameras is not None:
        if len(cameras) != len(paths):
            raise EStopError(f"{len(cameras)} cameras for {len(paths)} photos: give one camera per photo.")
        sized = next((c for c in cameras if (c.get("width"), c.get("height")) not in
                      ((None, None), (photos.width, photos.height))), None)
        if sized is not None:  # a camera's focal length and centre are in its own photo's pixels
            raise EStopError(f"The cameras are for {sized['width']}x{sized['height']} photos and these photos are "
                             f"{photos.width}x{photos.height}: use photos of the size the cameras were made for.")
        cams = [dict(c, path=p, width=photos.width, height=photos.height) for c, p in zip(cameras, paths)]
        check = triangulate_given_cameras(cams, options, steps)
        if options.mode == "TURNTABLE":
            check = replace(check, **BOOTH_CAMERAS)
        reprojection = check.reprojection_error
        if check.verdict:
            warnings.append(check.verdict)
    else:
        if options.mode == "TURNTABLE" and not known_masks:  # the backdrop stands still while the figure turns: ignore it
            separated = list(_two_at_once(lambda p: silhouette(read_photo(p), options.silhouette_threshold,
                                                               doubtful=True), paths))
            for p, (mask, doubt) in zip(paths, separated):
                known_masks[p], doubts[p] = mask, doubt
        cams, reprojection = solve_cameras(paths, photos, options, steps,
                                           [known_masks[p] for p in paths] if known_masks else None)
        if options.mode == "TURNTABLE" and len(cams) < 0.7 * len(paths):
            # plain clay gives SIFT too little to match: the turntable's equal steps and the silhouettes do
            from .turntable import turntable_cameras

            solved = len(cams)
            fit = turntable_cameras([known_masks[p] for p in paths], options.photos_per_turn, photos.focal_px,
                                    lambda f: steps.poll(0.6 + 0.4 * f, "Fitting the turntable's cameras to the "
                                                                        "silhouettes"))
            cams = [dict(c, path=p) for c, p in zip(fit.cameras, paths)]
            reprojection = float("nan")
            warnings.append(f"Too few features matched between the photos ({solved} of {len(paths)} cameras "
                            "solved from them): the cameras come from the turntable's equal steps, fitted to the silhouettes "
                            f"({100 * fit.coherence:.0f} % of the silhouettes explained).")
            if fit.coherence < 0.85:  # right rings explain 90 % and more at the fit's coarse hull
                warnings.append("The silhouettes fit no turntable ring well, so these cameras are unreliable: check "
                                "the silhouettes (eye button; a figure close to the backdrop's colour loses parts) "
                                "and the photos per turn, or give a calibration.")
        elif not cams:
            raise EStopError(
                "No camera could be solved from the photos: the figure needs more texture, or photograph it standing "
                "on the turntable mat (Save Turntable Mat, printed), or use Turntable mode with the photos per turn "
                "(cameras from the turntable's equal steps), or give a calibration (Calibrated mode).")
        cams = upright_cameras(cams)
        if options.mode == "TURNTABLE" and not np.isnan(reprojection):  # SfM's cameras, not the steps'
            cams = turntable_frame(cams, paths)
    registered = len(cams)
    if registered < 0.7 * len(paths):
        warnings.append(
            f"Only {registered} of {len(paths)} photos got a camera: the figure needs more texture "
            "(paint marks or stickers on the base), or use Turntable mode, or give a calibration.")

    steps.begin("silhouettes", "Separating the figure from the backdrop")
    images = list(_two_at_once(lambda c: read_photo(c["path"]), cams))
    unknown = [(c["path"], image) for c, image in zip(cams, images) if c["path"] not in known_masks]
    separated = list(_two_at_once(lambda item: silhouette(item[1], options.silhouette_threshold, doubtful=True),
                                  unknown))
    for (path, _), (mask, doubt) in zip(unknown, separated):
        known_masks[path], doubts[path] = mask, doubt
    masks = [known_masks[c["path"]] for c in cams]
    doubts = [doubts.get(c["path"], np.zeros_like(m)) for c, m in zip(cams, masks)]
    if min(m.mean() for m in masks) < 1e-4:
        raise EStopError("In some photos nothing stands out from the backdrop: lower the silhouette threshold "
                         "or shoot on a plainer backdrop.")
    if not given_masks:  # a matte is the truth; separated silhouettes lose pale paint as holes
        masks = settle_silhouette_holes(cams, masks)

    steps.begin("hull", "Carving the visual hull")
    loose = [m | d for m, d in zip(masks, doubts)]

    def coverages():  # the outline between pixels, where the photos (or the mattes) put it
        if given_masks:
            return [mattes[c["path"]] if mattes[c["path"]].dtype.kind == "f" else None for c in cams]
        return list(_two_at_once(lambda item: outline_coverage(*item), zip(images, masks)))

    grid = figure_grid(cams, masks, options.hull_resolution, options.hull_dissent, loose)
    hull = hull_field(grid, cams, masks, options.hull_dissent, loose, coverages=coverages())
    if (hull < 0).sum() < 8:
        raise EStopError("The silhouettes do not agree on any volume: check the cameras (or the capture mode) "
                         "and the silhouette threshold.")
    if options.remove_ground:
        plane = ground_plane(grid, hull, cams, masks)
        if plane is not None:
            steps.begin("ground", "Taking away the ground")
            textured = ground_pixels(cams, images, masks, plane, grid.spacing)
            if textured is not None:  # a turntable mat: carve again without it, and cut at its plane
                flat, plane = textured
                if given_masks:
                    masks = [_main_parts(m & ~f) for m, f in zip(masks, flat)]
                    loose = [(m | d) & ~f for m, d, f in zip(masks, doubts, flat)]
                else:  # separated again: the backdrop between two legs was a hole only while the mat closed it
                    separated = list(_two_at_once(lambda pair: silhouette(pair[0], options.silhouette_threshold, True,
                                                                          pair[1]), zip(images, flat)))
                    masks = settle_silhouette_holes(cams, [m for m, _ in separated])
                    loose = [m | d for m, (_, d) in zip(masks, separated)]
                grid = figure_grid(cams, masks, options.hull_resolution, options.hull_dissent, loose)
                hull = hull_field(grid, cams, masks, options.hull_dissent, loose, coverages=coverages())
            hull = cut_below_ground(grid, hull, plane)
    field_ = np.clip(hull / grid.truncation, -1.0, 1.0)
    scale = options.stereo_scale or stereo_pixel_scale(cams, grid)
    if options.stereo and options.colmap_binary:
        steps.begin("stereo", "Matching the photos (COLMAP PatchMatch)")
        with tempfile.TemporaryDirectory(dir=options.workspace or None) as workspace:
            depths = colmap_depth_maps(options.colmap_binary, cams, masks, _depth_range(cams, grid),
                                       scale, workspace, steps.report)
    elif options.stereo:
        steps.begin("stereo", "Matching the photos (plane sweep)")
        depths = []
        for depth in _two_at_once(lambda i: plane_sweep_depth(i, cams, images, masks, grid, hull, options, scale),
                                  range(len(cams))):
            depths.append(depth)
            steps.report(len(depths) / len(cams), f"Depth map {len(depths)} of {len(cams)}")
        # COLMAP's maps are checked for geometric consistency by PatchMatch itself; the sweep's here
        depths = consistent_depths(cams, depths, scale, 1.5 * grid.spacing, options.min_agreeing,
                                   options.neighbours)
    if options.stereo:
        steps.begin("fusion", "Fusing the depth maps")
        field_ = fuse_depths(grid, field_, cams, depths, scale)
    steps.begin("surface", "Building the surface")
    V, F = surface_from_field(grid, field_, options.poisson_depth)
    if cameras is None:  # solved cameras: stand the figure on the ground (z = 0) at the origin
        base = np.array([*V[:, :2].mean(axis=0), V[:, 2].min()])
        V = V - base
        cams = [_moved(c, np.eye(3), base) for c in cams]
    steps.begin("colour", "Colouring from the photos")
    colours = vertex_colours(V, F, cams, images)
    steps.end()
    return Reconstruction(V, F, colours, cams, registered, len(paths), reprojection, warnings, steps.timings)


# --- cameras -------------------------------------------------------------------------------------

def turntable_pairs(count, per_turn=0, reach=3):
    """Image index pairs for a turntable: each photo with the next ``reach`` on its ring (wrapping
    around) and the nearest few on the next ring."""
    per_turn = per_turn or count
    pairs = set()
    for i in range(count):
        ring, k = divmod(i, per_turn)
        size = min(per_turn, count - ring * per_turn)
        for step in range(1, reach + 1):
            pairs.add((i, ring * per_turn + (k + step) % size))
        upper = (ring + 1) * per_turn
        if upper < count:
            size_up = min(per_turn, count - upper)
            centre = round(k * size_up / size)
            for step in range(-2, 3):
                pairs.add((i, upper + (centre + step) % size_up))
    return sorted((min(a, b), max(a, b)) for a, b in pairs if a != b)


class _Cancellable:
    """A pycolmap CancellationToken that a watcher thread cancels once the caller asks to (pycolmap's
    long calls take a token but call nothing back); leaving the block then raises EStopError."""

    def __init__(self, steps):
        import pycolmap

        self.token, self.steps, self._stop = pycolmap.CancellationToken(), steps, threading.Event()

    def __enter__(self):
        def watch():
            while not self._stop.wait(0.25):
                if not self.steps.poll():
                    self.token.cancel()
                    return

        self._watcher = threading.Thread(target=watch, name="E-StopMotion cancel", daemon=True)
        self._watcher.start()
        return self.token

    def __exit__(self, kind, error, trace):
        self._stop.set()
        self._watcher.join()
        if self.token.is_cancelled and (kind is None or issubclass(kind, InterruptedError)):  # pycolmap's
            raise EStopError("Reconstruction cancelled.") from error


def _extract_features(database, folder, names, options, token, single_camera, camera_params=None, masks=None):
    """SIFT features into ``database``: one SIMPLE_PINHOLE camera for all photos (to be solved),
    or a PINHOLE camera per photo (given cameras replace them); ``camera_params``: COLMAP's
    starting values ("f,cx,cy"), ``masks``: where features may be found."""
    import pycolmap

    pycolmap.logging.minloglevel = 2  # warnings and errors only: the progress bar says what happens
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = "SIMPLE_PINHOLE" if single_camera else "PINHOLE"
    if camera_params:
        reader.camera_params = camera_params
    if masks is not None:
        reader.mask_path = os.path.join(os.path.dirname(database), "masks")
        for name, mask in zip(names, masks):
            target = os.path.join(reader.mask_path, name + ".png")
            os.makedirs(os.path.dirname(target), exist_ok=True)
            grown = _dilate(mask, max(3, int(0.02 * max(mask.shape))))
            pycolmap.Bitmap.from_array(np.where(grown, 255, 0).astype(np.uint8)).write(target)
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.sift.max_num_features = options.max_features
    extraction.sift.peak_threshold = 0.002  # clay has soft texture: COLMAP's default finds too few points
    mode = pycolmap.CameraMode.SINGLE if single_camera else pycolmap.CameraMode.PER_IMAGE
    pycolmap.extract_features(database, folder, image_names=names, camera_mode=mode, reader_options=reader,
                              extraction_options=extraction, device=pycolmap.Device.cpu, cancellation_token=token)


def _match_pairs(database, names, pairs, token):
    import pycolmap

    pair_file = os.path.join(os.path.dirname(database), "pairs.txt")
    with open(pair_file, "w") as out:
        for a, b in pairs:
            out.write(f"{names[a]} {names[b]}\n")
    pairing = pycolmap.ImportedPairingOptions()
    pairing.match_list_path = pair_file
    pycolmap.match_image_pairs(database, pairing_options=pairing, device=pycolmap.Device.cpu,
                               cancellation_token=token)


def solve_cameras(paths, photos, options, steps, masks=None):
    """Cameras of the photos pycolmap can register, and the mean reprojection error (px)."""
    import pycolmap

    folder, names = image_names(paths)
    with tempfile.TemporaryDirectory(dir=options.workspace or None) as workspace, _Cancellable(steps) as token:
        database = os.path.join(workspace, "database.db")
        steps.report(0.05, "Finding features")
        focal = f"{photos.focal_px},{photos.width / 2},{photos.height / 2}" if photos.focal_px else None
        _extract_features(database, folder, names, options, token, True, focal, masks)
        steps.report(0.25, "Matching features")
        if options.mode == "TURNTABLE":
            _match_pairs(database, names, turntable_pairs(len(names), options.photos_per_turn), token)
        else:
            pycolmap.match_exhaustive(database, device=pycolmap.Device.cpu, cancellation_token=token)
        steps.report(0.6, "Solving camera poses")
        mapping = pycolmap.IncrementalPipelineOptions()
        mapping.ba_refine_principal_point = False
        placed = []

        def next_image():
            placed.append(1)
            steps.poll(0.6 + 0.4 * min(len(placed) / len(paths), 1.0), f"Solving camera poses ({len(placed)} placed)")

        models = pycolmap.incremental_mapping(database, folder, os.path.join(workspace, "sparse"), options=mapping,
                                              next_image_callback=next_image, cancellation_token=token)
    if not models:
        return [], float("inf")
    model = max(models.values(), key=lambda m: m.num_reg_images())
    by_name = {name: path for name, path in zip(names, paths)}
    cams = []
    for image in sorted(model.images.values(), key=lambda im: names.index(im.name) if im.name in names else 0):
        if not image.has_pose:
            continue
        pose = image.cam_from_world() if callable(image.cam_from_world) else image.cam_from_world
        camera = model.cameras[image.camera_id]
        cams.append({"K": np.array(camera.calibration_matrix()), "R": np.array(pose.rotation.matrix()),
                     "t": np.array(pose.translation), "width": camera.width, "height": camera.height,
                     "path": by_name[image.name]})
    return cams, float(model.compute_mean_reprojection_error())


@dataclass(frozen=True)
class CalibrationCheck:
    """How well given cameras fit their photos: SIFT matches between neighbouring photos (verified
    by their own two-view geometry, whatever the cameras say) triangulated with the cameras."""
    matches: int               # verified feature matches between neighbouring photos
    points: int                # of those, triangulated onto the given cameras
    reprojection_error: float  # px, mean over the points (inf without any)

    # what the cameras come from, as the messages name it, and what to check and do when they do not fit
    origin: str = "the calibration"
    check: str = "that the calibration file belongs to these photos, in this order"
    instead: str = "use Free capture"

    MIN_MATCHES = 100  # fewer, and the photos say too little to judge the calibration by

    @property
    def verdict(self):
        """None when the cameras fit; else what the artist is told (two cases, two messages)."""
        if self.points >= 10 and self.reprojection_error <= 2.0:
            return None
        if self.matches < self.MIN_MATCHES:
            return (f"The photos have too little texture to check {self.origin} against them (only {self.matches} "
                    "feature matches between neighbouring photos): it is used as given. If the mesh comes out "
                    f"wrong, check {self.check}.")
        return (f"{self.origin[0].upper()}{self.origin[1:]} does not fit the photos ({self.points} points triangulated "
                f"from {self.matches} feature matches, mean reprojection error {self.reprojection_error:.1f} px): "
                f"check {self.check}, or {self.instead}.")


# Given cameras in Turntable mode are another key pose's, reused for photos from its booth.
BOOTH_CAMERAS = dict(origin="the booth's cameras",
                     check="that these photos were taken in the booth of the key pose whose cameras they reuse, the "
                           "same way and in the same order",
                     instead="clear 'Same Booth As' to solve this pose's own cameras")


def triangulate_given_cameras(cams, options, steps):
    """A ``CalibrationCheck`` of the given cameras: SIFT matches between neighbouring views,
    triangulated onto the cameras by pycolmap's triangulate_points."""
    import pycolmap

    folder, names = image_names([c["path"] for c in cams])
    focus = _focus(cams)
    # wider than stereo's neighbours: SIFT still matches a few points across sparse rings (45 degrees apart)
    pairs = sorted({(min(i, j), max(i, j)) for i in range(len(cams))
                    for j in _neighbours(i, cams, 6, focus, max_angle=65.0)})
    with tempfile.TemporaryDirectory(dir=options.workspace or None) as workspace, _Cancellable(steps) as token:
        database = os.path.join(workspace, "database.db")
        steps.report(0.05, "Finding features")
        _extract_features(database, folder, names, options, token, False)
        steps.report(0.4, "Matching features")
        _match_pairs(database, names, pairs, token)
        steps.report(0.8, "Checking the calibration (triangulating)")
        db = pycolmap.Database.open(database)
        ids = {image.name: (image.image_id, image.camera_id) for image in db.read_all_images()}
        matches = int(db.num_inlier_matches())
        db.close()  # before the folder goes (Windows keeps open files)
        given = os.path.join(workspace, "given")
        write_text_model(given, cams, names, ids=[ids[name] for name in names])
        model = pycolmap.triangulate_points(pycolmap.Reconstruction(given), database, folder,
                                            os.path.join(workspace, "triangulated"), cancellation_token=token)
    points = model.num_points3D()
    return CalibrationCheck(matches, points, float(model.compute_mean_reprojection_error()) if points else float("inf"))


def _moved(cam, R, c):
    """The camera in the frame X' = R (X - c)."""
    return dict(cam, R=cam["R"] @ R.T, t=cam["R"] @ c + cam["t"])


def upright_cameras(cams):
    """Solved cameras (in the solver's arbitrary frame) turned so the ring's axis is +Z, the point
    they all look at in the origin."""
    from .camera import ring_up_axis, rotation_onto_z

    if len(cams) < 3:
        return cams
    centres = np.array([_centre(c) for c in cams])
    ups = np.array([-c["R"][1] for c in cams])  # image y points down
    try:
        R = rotation_onto_z(ring_up_axis(centres, ups))
    except EStopError:  # the cameras stand on a line: no ring to take the axis from
        R = np.eye(3)
    focus = _focus(cams)
    return [_moved(c, R, focus) for c in cams]


def turntable_frame(cams, paths):
    """Upright cameras of a turntable put in the frame the turntable's steps give (core.turntable):
    the first photo's camera at azimuth 0 (on -Y), its distance to the point the cameras look at 1.
    SfM leaves the turn and the scale free; in one frame, every key pose shot in the same booth
    comes out in the same place, size and heading, as a shot's key poses must."""
    first = next((c for c in cams if c["path"] == paths[0]), cams[0])
    centre = _centre(first)
    azimuth = np.arctan2(centre[0], -centre[1])
    c, s = np.cos(azimuth), np.sin(azimuth)
    turn = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # about Z by -azimuth
    scale = 1.0 / np.linalg.norm(centre)
    return [dict(cam, R=cam["R"] @ turn.T, t=scale * cam["t"]) for cam in cams]


def _focus(cams):
    """The point nearest to every camera's optical axis."""
    A, b = np.zeros((3, 3)), np.zeros(3)
    for cam in cams:
        a = cam["R"][2]
        P = np.eye(3) - np.outer(a, a)
        A += P
        b += P @ _centre(cam)
    return np.linalg.lstsq(A, b, rcond=None)[0]


# --- silhouettes and hull ------------------------------------------------------------------------

def _disk(radius):
    r = int(radius)
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return x * x + y * y <= r * r


def _dilate(mask, radius):
    from scipy.ndimage import binary_dilation
    return binary_dilation(mask, structure=_disk(radius))


def _two_at_once(function, items):
    """``function(item)`` for each of ``items``, in order, two at a time on two threads: numpy,
    scipy.ndimage and the PNG decoder let go of the interpreter (a photo's silhouette takes 0.26 s
    alone, 0.17 s two at a time). When the caller stops early (a cancel), the items not begun are
    dropped, not waited for."""
    pool = ThreadPoolExecutor(2)
    try:
        yield from pool.map(function, items)
    finally:
        pool.shutdown(cancel_futures=True)


def _window_mean(values, where, window):
    """Per pixel, the mean of ``values`` (an image, one or more channels) over the ``where`` pixels
    of its window x window neighbourhood, and the share of them there."""
    from scipy import ndimage

    share = ndimage.uniform_filter(where.astype(np.float32), window)
    if values.ndim == 3:
        total = ndimage.uniform_filter(values * where[..., None], (window, window, 1))
        return total / np.maximum(share, 1e-6)[..., None], share
    return ndimage.uniform_filter(values * where, window) / np.maximum(share, 1e-6), share


def _chroma(rgb, backdrop):
    """How far each colour's chromaticity (its colour at unit brightness) is from the backdrop's."""
    total = rgb.sum(axis=-1, keepdims=True)
    return np.linalg.norm(rgb / np.maximum(total, 1e-6) - backdrop / backdrop.sum(), axis=-1)


def _border(rgb):
    """The colours of a photo's border, 2 % of its size wide: the backdrop's, mostly."""
    band = max(2, int(0.02 * min(rgb.shape[:2])))
    return np.concatenate([rgb[:band].reshape(-1, 3), rgb[-band:].reshape(-1, 3),
                           rgb[:, :band].reshape(-1, 3), rgb[:, -band:].reshape(-1, 3)])


def silhouette(image, threshold=0.12, doubtful=False, ground=None):
    """Where the figure is: pixels whose colour is further than ``threshold`` (0..1) from the
    backdrop's (the median colour of the photo's border) and not a shadow on it, with the pixels of
    the figure's hue joined to them (its washed-out lit side on a pale backdrop), small holes
    filled unless they are a pale backdrop's own colour (pale paint, or the backdrop seen through a slit
    between two legs: ``settle_silhouette_holes`` tells them apart; larger holes are the backdrop seen
    through the figure, between an arm and the body), specks dropped.

    Along the outline each pixel is cut at half coverage, whatever the threshold: it is figure when
    its colour is more than half way from what lies behind it there to the figure's beside it, which
    keeps the outline where it is for low- and high-contrast figures.

    ``doubtful``: also return the pixels left out that are nearer the threshold than the backdrop,
    on the way from it to the figure's colour (a shadowed crevice on a black backdrop, a pale patch
    on a white one; not shadows on the backdrop, nor the outline's blur beside a pale one, nor the
    lit turntable, whiter than the backdrop), which the hull lets other views outvote.

    ``ground``: the pixels of a patterned ground (``ground_pixels``), taken out with the outline's
    blur beside them before holes are filled: the backdrop seen between two legs above the mat is a
    hole only while the mat closes it."""
    from scipy import ndimage

    rgb = np.asarray(image, dtype=np.float32) / 255.0
    h, w = rgb.shape[:2]
    taken = np.zeros((h, w), dtype=bool) if ground is None else ground
    border = _border(rgb)
    backdrop = np.median(border, axis=0)
    distance = np.linalg.norm(rgb - backdrop, axis=2) / np.sqrt(3.0)
    mask = distance > threshold
    shadow = np.zeros_like(mask)
    dark_backdrop = _black(backdrop)
    if mask.any() and not dark_backdrop:  # (a black backdrop shows no shadows)
        # A shadow on the backdrop (on the turntable round the feet) is the backdrop's colour,
        # darker: its chromaticity is the backdrop's, where the figure's own is further off. A figure
        # about as grey as the backdrop keeps all it has; dark paint, darker than soft shadows, stays.
        total = rgb.sum(axis=2)
        chroma = _chroma(rgb, backdrop)
        # the figure's hue where the silhouette is smooth: a turntable mat's colours are not the figure's
        grey = total / 3
        spread = np.sqrt(np.maximum(ndimage.uniform_filter(grey * grey, 5) - ndimage.uniform_filter(grey, 5) ** 2, 0))
        smooth = mask & (spread < 0.04) & ~taken  # (nor its plain blobs, once they are known)
        hued = 0.25 * np.median(chroma[smooth if smooth.sum() > 0.1 * mask.sum() else mask])
        ratio = total / backdrop.sum()
        # Beside the figure its light tints the shadow (the contact shadow between two feet: a third
        # of the figure's chroma): a pixel clearly darker than the backdrop is shadow when its hue is
        # nearer the backdrop's than the figure's. Nearly as bright as the backdrop, it may be the
        # washed-out lit side, which keeps the stricter rule.
        shadow = (ratio > 0.5) & (ratio < 1.0) & ((chroma < hued) | ((chroma < 2 * hued) & (ratio < 0.9)))
        mask &= ~shadow
        # The key light washes a pale figure's lit side out nearly to a white backdrop's colour (cream
        # clay lost 6 % of its outline as bays, and the hull a slice on that side from every view). Its
        # hue stays the figure's, which neither the backdrop nor a shadow on it has: such pixels
        # joined to the figure are figure. The floor is above the backdrop's own colour noise.
        noise = np.percentile(_chroma(border, backdrop), 99)
        mask = ndimage.binary_propagation(mask, mask=mask | ((chroma > max(hued, 4.0 * noise, 0.01)) & ~shadow))
    edge, box = _outline_box(mask)
    # Along the outline a pixel mixes the figure's colour beside it with what is behind it there
    # (the backdrop, the turntable, a shadow on it) by its coverage: it is figure when more than half
    # the way from the one to the other. Light mixes linearly, but whether a photo's values are
    # linear (raw) or sRGB-encoded is not known, and half the way lies elsewhere in each: a pixel that
    # either reading calls more than half covered is kept, the hull's safe side. Beside a pale
    # backdrop that is the linear reading (the sRGB one cut at 60 % coverage, 0.4 px inside the
    # outline), beside a dark one the sRGB reading. A black backdrop shows no shadows: what is behind
    # is the backdrop itself (the dim pixels beside the outline are the figure's shadowed edges).
    enclosed = ndimage.binary_fill_holes(mask) & ~mask
    rgb_, mask_, edge_, enclosed_, distance_ = rgb[box], mask[box], edge[box], enclosed[box], distance[box]
    inside = mask_ & ~edge_
    covered = _coverage(rgb_, inside, ~mask_ & ~edge_ & ~enclosed_, backdrop) > 0.5
    # Beside a hole what is behind is unknown (the backdrop seen through, or a patch of pale paint,
    # whose rim on the outline a cut at half the way to the backdrop would open into a bay that is
    # then never filled): there a pixel is cut at half the distance of the figure pixels around it.
    around, _ = _window_mean(distance_, inside, 7)
    by_hole = ndimage.binary_dilation(enclosed_, _disk(2))
    figure_pixel = np.where(by_hole, distance_ > 0.5 * around, covered) & (distance_ > threshold / 3.0)
    mask_[edge_] = figure_pixel[edge_]  # (mask_ is a view of mask)
    if taken.any():
        mask = _outline_against_ground(rgb, mask & ~taken, taken)
    mask = ndimage.binary_opening(mask, structure=_disk(1))
    mask = ndimage.binary_closing(mask, structure=_disk(max(1, int(0.0015 * np.hypot(h, w)))), border_value=0)
    holes, count = ndimage.label(ndimage.binary_fill_holes(mask) & ~mask)
    if count:
        # A hole of a pale backdrop's own colour may be a slit between two legs as well as a pale patch:
        # only the other photos tell (settle_silhouette_holes), and a slit filled here cut the legs' inner
        # sides from that view. A hole of other colours (a highlight's hue, a shade) is the figure's, and
        # so, most often, is a black backdrop's colour: a shadowed crevice (left to the other photos, the
        # Middlebury temple's hull lost 0.0017 IoU at 16 photos).
        sizes = np.bincount(holes.ravel())[1:]
        clear = np.bincount(holes.ravel(), distance.ravel() < 0.5 * threshold)[1:]
        unlike = (clear < 0.5 * sizes) | dark_backdrop
        mask |= np.isin(holes, 1 + np.flatnonzero((sizes < 0.01 * mask.sum()) & unlike))
    mask = _main_parts(mask & ~taken)  # (the mat seen through a gap is no hole to fill)
    if doubtful:
        # Beside a pale backdrop the pixels just outside the outline are its blur, which the
        # coverage cut has decided: as doubts they let a few views' rims be outvoted, and the hull
        # kept a skin the rims had carved (the booth biped 0.193 -> 0.185 % Chamfer without it).
        # Beside a black one they may be the figure's dim edges, which stay doubtful.
        near = mask if dark_backdrop else _dilate(mask, 1)
        doubt = ~near & ~shadow & ~taken & (distance > 0.5 * threshold)
        if doubt.any() and mask.any():
            # nearer the figure's colour than the backdrop's is not enough: a doubt lies on the way from
            # the backdrop to the figure's nearest colour (the lit turntable, whiter than the backdrop,
            # is off that way, and as a doubt kept a skirt round the feet that fewer views could carve)
            nearest = ndimage.distance_transform_edt(~mask, return_distances=False, return_indices=True)
            towards = rgb[nearest[0], nearest[1]] - backdrop
            along = ((rgb - backdrop) * towards).sum(axis=2)  # (|rgb - backdrop| is distance * sqrt(3))
            doubt &= along > np.sqrt(1.5) * distance * np.linalg.norm(towards, axis=2)
        return mask, doubt
    return mask


def _outline_box(mask):
    """The outline's pixels (the mask's outermost ones and the first outside it), and the box round
    them 3 pixels wider (the whole photo without any): only they are decided, from windows of 7
    about them, so the work stays in the box (the same values, in a third of the time on a
    turntable photo)."""
    from scipy import ndimage

    edge = _dilate(mask, 1) & ~ndimage.binary_erosion(mask, _disk(1))
    rows, cols = np.nonzero(edge)
    if not len(rows):
        return edge, np.s_[:, :]
    return edge, np.s_[max(rows.min() - 3, 0):rows.max() + 4, max(cols.min() - 3, 0):cols.max() + 4]


def _black(backdrop):
    """Whether a backdrop's colour is black: it shows no shadows, and beside the outline what is
    behind the figure is the backdrop itself."""
    return backdrop.sum() <= 0.3


def _coverage(rgb, inside, outside, backdrop):
    """Per pixel, how far its colour lies along the way from what is behind it (the mean of the
    ``outside`` pixels in its window of 7, or the ``backdrop``, always beside a black one) to the
    figure's beside it (that of the ``inside`` ones): its coverage, read both as linear and as sRGB
    values, the larger kept (see ``silhouette``)."""
    dark_backdrop = _black(backdrop)

    def half_way(values, backdrop_value):
        figure, _ = _window_mean(values, inside, 7)
        behind, seen = _window_mean(values, outside, 7)
        behind[(seen < 1e-3) | dark_backdrop] = backdrop_value
        across = figure - behind
        return ((values - behind) * across).sum(axis=2) / np.maximum((across * across).sum(axis=2), 1e-9)

    return np.maximum(half_way(rgb, backdrop), half_way(srgb_to_linear(rgb, np.float32),
                                                        srgb_to_linear(backdrop, np.float32)))


def outline_coverage(image, mask):
    """How much of each pixel the figure covers (0..1) along the outline of its silhouette ``mask``
    (``silhouette``'s), 1 inside and 0 outside it elsewhere: a hull carved by the coverage's
    half-way line (``_signed_pixel_distance``) has the mask's shape, with its outline where the
    photo puts it between two pixels rather than at their border (up to half a pixel off)."""
    from scipy import ndimage

    rgb = np.asarray(image, dtype=np.float32) / 255.0
    backdrop = np.median(_border(rgb), axis=0)
    coverage = mask.astype(np.float32)
    edge, box = _outline_box(mask)
    if not edge.any():
        return coverage
    mask_, edge_ = mask[box], edge[box]
    enclosed = ndimage.binary_fill_holes(mask_) & ~mask_  # (behind a hole lies the unknown)
    read = _coverage(rgb[box], mask_ & ~edge_, ~mask_ & ~edge_ & ~enclosed, backdrop)
    by_hole = ndimage.binary_dilation(enclosed, _disk(2))  # beside a hole: at the pixels' border, as the mask
    read[by_hole] = mask_[by_hole]
    coverage[box][edge_] = np.clip(read, 0.0, 1.0)[edge_]
    return coverage


def _outline_against_ground(rgb, mask, ground, layers=2, window=5):
    """The silhouette's outline where it meets the ground (the mat's colours, far from the
    backdrop's, make every blurred outline pixel there figure): an outline pixel beside the ground is
    kept when its colour is nearer the figure's beside it than the ground's, peeling up to ``layers``
    pixels (the render's and the lens's blur)."""
    from scipy import ndimage

    for _ in range(layers):
        inner = ndimage.binary_erosion(mask, _disk(1))
        edge = mask & ~inner & ndimage.binary_dilation(ground, _disk(1))
        if not edge.any():
            break
        figure, beneath = _window_mean(rgb, inner, window)[0], _window_mean(rgb, ground, window)[0]
        ground_like = np.linalg.norm(rgb - beneath, axis=2) < np.linalg.norm(rgb - figure, axis=2)
        peeled = edge & ground_like
        mask, ground = mask & ~peeled, ground | peeled
    return mask


def _main_parts(mask):
    """A silhouette without its specks: the parts of at least a fifth of the largest one's size."""
    from scipy import ndimage

    labels, count = ndimage.label(mask)
    if count > 1:
        sizes = np.bincount(labels.ravel())[1:]
        mask = np.isin(labels, 1 + np.flatnonzero(sizes >= 0.2 * sizes.max()))
    return mask


@dataclass
class VoxelGrid:
    origin: np.ndarray   # centre of voxel (0, 0, 0)
    spacing: float
    shape: tuple         # (nx, ny, nz)

    truncation_voxels: float = 3.0

    @property
    def truncation(self):
        return self.truncation_voxels * self.spacing

    def points(self, index=None):
        nx, ny, nz = self.shape
        index = np.arange(nx * ny * nz) if index is None else index
        z, rest = np.divmod(index, nx * ny)
        y, x = np.divmod(rest, nx)
        return self.origin + self.spacing * np.stack([x, y, z], axis=1)

    @property
    def centre(self):
        return self.origin + 0.5 * self.spacing * (np.array(self.shape) - 1)

    def corners(self):
        return self.origin + self.spacing * (np.array(self.shape) - 1) * np.array(
            [[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])

    def sample(self, values, X):
        """Trilinear lookup of a field given per voxel (flat, x fastest) at points ``X``; outside the
        grid, the nearest face's value (map_coordinates' order 1, mode 'nearest', by plain gathers:
        several times faster)."""
        shape = np.array(self.shape)
        if (shape < 2).any():
            from scipy.ndimage import map_coordinates
            nx, ny, nz = self.shape
            q = (np.asarray(X) - self.origin) / self.spacing
            return map_coordinates(values.reshape(nz, ny, nx), q[:, ::-1].T, order=1, mode="nearest")
        q = np.clip((np.asarray(X, dtype=np.float64) - self.origin) / self.spacing, 0.0, shape - 1)
        corner = np.minimum(q.astype(np.int64), shape - 2)
        f = q - corner
        nx, ny = self.shape[0], self.shape[1]
        index = corner[:, 0] + nx * (corner[:, 1] + ny * corner[:, 2])
        flat = np.asarray(values).ravel()
        fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]

        def along_x(i):
            return flat[i] * (1.0 - fx) + flat[i + 1] * fx

        def along_xy(i):
            return along_x(i) * (1.0 - fy) + along_x(i + nx) * fy

        return along_xy(index) * (1.0 - fz) + along_xy(index + nx * ny) * fz


def _project(cam, X, scale=1):
    """Array coordinates (column u, row v: pixel (i, j)'s centre is at (i, j)) and depth of points
    ``X`` in a camera, in its photo shrunk ``scale`` times. K's pixel coordinates have their origin
    at the photo's top-left corner (COLMAP's and Blender's convention), so a pixel's centre is at
    +0.5 there."""
    K, R, t = cam["K"], cam["R"], cam["t"]
    h = X @ (K @ R).T + K @ t  # homogeneous pixel coordinates in one product (K's last row is 0 0 1)
    z = h[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = h[:, 0] / z / scale - 0.5
        v = h[:, 1] / z / scale - 0.5
    return u, v, z


def _centre(cam):
    return -cam["R"].T @ cam["t"]


def pixel_rays(cam, u, v):
    """World directions through pixel coordinates ``u``, ``v`` (K's, from the top-left corner),
    scaled to unit camera depth: the point at depth z is ``_centre(cam) + z * ray``."""
    return np.stack([u, v, np.ones_like(u)], axis=1) @ np.linalg.inv(cam["K"]).T @ cam["R"]


def _depth_at(cam, depth, X, scale):
    """A depth map's depth (NaN where it has none or the point falls outside it) at the nearest
    pixel to each point ``X``, and the points' own depth in that camera."""
    u, v, z = _project(cam, X, scale)
    h, w = depth.shape
    iu, iv = np.rint(u).astype(np.int64), np.rint(v).astype(np.int64)
    inside = (z > 0) & (iu >= 0) & (iv >= 0) & (iu < w) & (iv < h)
    d = np.full(len(X), np.nan)
    d[inside] = depth[iv[inside], iu[inside]]
    return d, z


def _signed_pixel_distance(mask, reach=None, coverage=None):
    """Per pixel: distance to the silhouette's edge, positive outside, negative inside.

    With ``reach`` (pixels), exact only within that of the silhouette's bounding box, and beyond it
    the distance to that box: less than the true one, but at least ``reach``. A hull clips its
    field a few voxels out, so the transform need only cover the box, often a tenth of the photo.

    ``coverage``: how much of each pixel the figure covers (``outline_coverage``): then within 3
    pixels of the outline the distance is to where the coverage crosses a half (read between each
    pair of neighbouring pixels across the outline), along the outline's normal there. Without it
    the outline runs along the pixels' borders."""
    from scipy.ndimage import distance_transform_edt

    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if reach is None or not len(rows):
        out = (distance_transform_edt(~mask) - distance_transform_edt(mask)).astype(np.float32)
        return out if coverage is None or not len(rows) else _subpixel_outline(out, mask, coverage)
    h, w = mask.shape
    dy = np.maximum(np.maximum(rows[0] - np.arange(h), np.arange(h) - rows[-1]), 0).astype(np.float32)
    dx = np.maximum(np.maximum(cols[0] - np.arange(w), np.arange(w) - cols[-1]), 0).astype(np.float32)
    out = np.sqrt(dy[:, None] ** 2 + dx[None, :] ** 2)
    r0, r1 = max(rows[0] - reach, 0), min(rows[-1] + reach + 1, h)
    c0, c1 = max(cols[0] - reach, 0), min(cols[-1] + reach + 1, w)
    crop = mask[r0:r1, c0:c1]  # holds every silhouette pixel and the backdrop around them: exact in it
    out[r0:r1, c0:c1] = distance_transform_edt(~crop) - distance_transform_edt(crop)
    return out if coverage is None else _subpixel_outline(out, mask, coverage)


def _subpixel_outline(distance, mask, coverage, band=3):
    """``distance`` (``_signed_pixel_distance``'s) within ``band`` pixels of the outline replaced
    by the distance to the coverage's half-way line, which crosses between the mask's pixels and
    their neighbours outside it (so the field's sign, and the hull's shape, stay the mask's)."""
    from scipy.ndimage import gaussian_filter
    from scipy.spatial import cKDTree

    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    box = np.s_[max(rows[0] - band - 1, 0):rows[-1] + band + 2, max(cols[0] - band - 1, 0):cols[-1] + band + 2]
    out = distance.copy()
    distance, mask, coverage = out[box], mask[box], np.asarray(coverage)[box]  # (out[box] is a view)
    # where the mask is not the coverage's half (a hole filled, a mat taken away) its pixels' border stands
    c = np.where(mask == (coverage >= 0.5), coverage, mask).astype(np.float32)
    points, normals = [], []
    gy, gx = (g[1:-1, 1:-1] for g in np.gradient(np.pad(gaussian_filter(c, 1.0), 1, mode="edge")))  # (one row too)
    for axis in (0, 1):  # the crossings between neighbours down the columns, then along the rows
        a = [slice(None), slice(None)]
        b = list(a)
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        first, second = mask[tuple(a)], mask[tuple(b)]
        r, k = np.nonzero(first != second)
        step = np.zeros((len(r), 2))
        step[:, axis] = 1.0
        p = np.stack([r, k], axis=1).astype(np.float64)  # the first pixel of each pair
        inner = first[r, k]  # whether the first is the inside one
        ca, cb = c[tuple(a)][r, k], c[tuple(b)][r, k]
        c_in, c_out = np.where(inner, ca, cb), np.where(inner, cb, ca)
        t = (c_in - 0.5) / np.maximum(c_in - c_out, 1e-6)  # from the inside pixel towards the outside one
        start = np.where(inner[:, None], p, p + step)
        direction = np.where(inner[:, None], step, -step)
        points.append(start + t[:, None] * direction)
        at = (start[:, 0].astype(np.int64), start[:, 1].astype(np.int64))
        n = -np.stack([gy[at], gx[at]], axis=1)  # out of the figure: down the coverage
        length = np.linalg.norm(n, axis=1)
        normals.append(np.where(length[:, None] > 1e-6, n / np.maximum(length, 1e-12)[:, None], direction))
    P, N = np.concatenate(points), np.concatenate(normals)
    if not len(P):  # (a mask filling the photo)
        return out
    near = np.nonzero(np.abs(distance) <= band)
    X = np.stack(near, axis=1).astype(np.float64)
    nearest = cKDTree(P).query(X)[1]
    offset = X - P[nearest]
    across = np.abs(np.einsum("ij,ij->i", offset, N[nearest]))
    # the crossings lie less than a pixel apart along the outline: to the side of the nearest by
    # more than half of that, the pixel is past a corner's end, and as far again from the line
    along = np.maximum(np.sqrt(np.maximum((offset * offset).sum(axis=1) - across * across, 0.0)) - 0.5, 0.0)
    distance[near] = np.where(mask[near], -1.0, 1.0) * np.sqrt(across * across + along * along)
    return out


def _bilinear_inside(image, u, v):
    """Bilinear lookup at points inside an image of at least 2 x 2 pixels (0 <= u <= w - 1,
    0 <= v <= h - 1), as map_coordinates' order 1 but by plain gathers: several times faster."""
    h, w = image.shape
    iu, iv = np.minimum(u.astype(np.int64), w - 2), np.minimum(v.astype(np.int64), h - 2)
    fu, fv = u - iu, v - iv
    flat = image.ravel()
    i = iv * w + iu
    top = flat[i] * (1.0 - fu) + flat[i + 1] * fu
    bottom = flat[i + w] * (1.0 - fu) + flat[i + w + 1] * fu
    return top * (1.0 - fv) + bottom * fv


def _sample_image(image, u, v, order=1, cval=np.nan):
    """``image`` at array coordinates ``u`` (column), ``v`` (row), ``cval`` outside it
    (map_coordinates' mode 'constant')."""
    h, w = image.shape
    if order == 1 and h >= 2 and w >= 2:  # the plane sweep's lookups: plain gathers, several times faster
        inside = (u >= 0) & (v >= 0) & (u <= w - 1) & (v <= h - 1)  # NaN coordinates are outside
        out = np.full(np.shape(u), cval, dtype=image.dtype)
        out[inside] = _bilinear_inside(image, u[inside], v[inside])
        return out
    from scipy.ndimage import map_coordinates
    return map_coordinates(image, np.stack([v, u]), order=order, mode="constant", cval=cval)


def _silhouette_distance_at(cam, distance, X):
    """One view's say on points ``X``: its signed silhouette distance (``_signed_pixel_distance``)
    there in world units at the point's depth, -inf where the photo does not see the point; and
    where it sees them."""
    (d,), inside = _silhouette_distances_at(cam, (distance,), X)
    return d, inside


def _project_into(cam, X, shape):
    """Points ``X`` in a photo of ``shape``: their pixel coordinates and depth, and whether the
    photo sees them (in front of it, inside the frame; NaN compares False)."""
    u, v, z = _project(cam, X)
    h, w = shape[:2]
    return u, v, z, (z > 0) & (u >= 0) & (v >= 0) & (u <= w - 1) & (v <= h - 1)


def _silhouette_distances_at(cam, distances, X):
    """``_silhouette_distance_at`` for several distance maps of one photo, from one projection."""
    u, v, z, inside = _project_into(cam, X, distances[0].shape)
    u, v, z = u[inside], v[inside], z[inside]
    out = []
    for distance in distances:
        d = np.full(len(X), -np.inf)
        d[inside] = _sample_image(distance, u, v) * z / cam["K"][0, 0]
        out.append(d)
    return out, inside


def _hull_values(X, cams, distances, min_views=2, dissent=0.0, loose=None):
    """Visual hull field at points ``X``: the largest silhouette distance over the views (world
    units, positive outside); points seen by fewer than ``min_views`` photos count as outside.

    ``dissent``: the share of the views that see a point that may call it outside while it stays
    in the hull (the value is then the largest but that many): none with few photos (each one
    carves what only it sees), one per 1 / ``dissent`` views, so one photo whose silhouette misses
    part of the figure (a dark crevice, a highlight on pale clay) cannot cut it away.
    ``loose``: per view, the distances to its silhouette with its doubtful pixels added
    (``silhouette``'s): only those pixels may then be outvoted, while the clear backdrop (the gap
    between two legs that one view alone sees through) carves from any view."""
    most = int(len(cams) * dissent)
    top = np.full((most + 1, len(X)), -np.inf)  # the most + 1 largest values, ascending
    sure = np.full(len(X), -np.inf)
    seen = np.zeros(len(X), dtype=np.int32)
    for k, (cam, distance) in enumerate(zip(cams, distances)):
        doubtful = loose is not None and loose[k] is not distance  # (a view without doubts shares its map)
        (d, *with_doubts), inside = _silhouette_distances_at(cam, (distance, loose[k]) if doubtful else
                                                             (distance,), X)
        if loose is not None:
            sure = np.maximum(sure, with_doubts[0] if doubtful else d)
        for row in top[::-1]:  # d into its place among the largest (a sort's cost, several times over)
            larger = np.maximum(row, d)
            d = np.minimum(row, d)
            row[:] = larger
        seen += inside
    # the views that do not see a point have no say: its dissent is a share of those that do
    allowed = (seen * dissent).astype(np.int64)
    value = np.maximum(np.take_along_axis(top, (most - np.minimum(allowed, most))[None], axis=0)[0], sure)
    value[seen < min_views] = np.inf
    return value


def _hull_distances(masks, loose, reaches, coverages=None):
    """The silhouettes' distance maps (``_signed_pixel_distance`` within ``reaches``, one per view,
    with their ``coverages`` when known), and those of the ``loose`` silhouettes (``_hull_values``;
    their doubtful pixels whole): a view whose silhouette has no doubtful pixels (every given mask)
    shares its strict map, which the hull then samples once."""
    coverages = coverages or [None] * len(masks)
    distances = [_signed_pixel_distance(m, r, c) for m, r, c in zip(masks, reaches, coverages)]
    if loose is None:
        return distances, None
    return distances, [d if np.array_equal(m, l) else
                       _signed_pixel_distance(l, r, None if c is None else np.where(l & ~m, 1.0, c))
                       for m, l, d, r, c in zip(masks, loose, distances, reaches, coverages)]


def figure_grid(cams, masks, resolution, dissent=0.0, loose=None):
    """A voxel grid around the figure: a coarse carve in the region all cameras look at, then
    that carve's bounding box with a margin, at ``resolution`` voxels along its longest side;
    ``dissent``, ``loose`` (silhouettes with their doubtful pixels): see ``_hull_values``."""
    centres = np.array([_centre(c) for c in cams])
    focus = _focus(cams)
    distance = np.median(np.linalg.norm(centres - focus, axis=1))
    half_fov = min(np.arctan(0.5 * min(c["width"], c["height"]) / c["K"][0, 0]) for c in cams)
    half = distance * np.tan(half_fov) * 1.2
    # the coarse carves need only the sign, which any reach keeps past a bilinear lookup's pixel
    distances, loose = _hull_distances(masks, loose, [3] * len(masks))
    lo, hi = focus - half, focus + half
    for _ in range(2):  # carve coarsely, shrink the box to what is left, once more
        n = 48
        spacing = (hi - lo).max() / (n - 1)
        grid = VoxelGrid(lo, spacing, tuple(np.maximum(2, np.ceil((hi - lo) / spacing).astype(int) + 1)))
        X = grid.points()
        inside = _hull_values(X, cams, distances, dissent=dissent, loose=loose) < 0
        if not inside.any():
            raise EStopError("The silhouettes do not agree on any volume: check the cameras (or the capture mode) "
                             "and the silhouette threshold.")
        lo, hi = X[inside].min(axis=0) - 2 * spacing, X[inside].max(axis=0) + 2 * spacing
    spacing = (hi - lo).max() / resolution
    lo, hi = lo - 3 * spacing, hi + 3 * spacing
    return VoxelGrid(lo, spacing, tuple(np.ceil((hi - lo) / spacing).astype(int) + 1))


def hull_field(grid, cams, masks, dissent=0.0, loose=None, chunk=1 << 20, coverages=None):
    """The visual hull's field over the grid (world units, positive outside); ``dissent``,
    ``loose``: see ``_hull_values``; ``coverages``: per view, how much of each pixel the figure
    covers (``outline_coverage``, or a matte's alpha), which puts the outline between pixels."""
    clip = 10 * grid.spacing
    reaches = []
    for cam in cams:  # the pixels that clip spans at the grid's nearest point (depth is linear: a corner)
        nearest = (grid.corners() @ cam["R"].T + cam["t"])[:, 2].min()
        reaches.append(int(np.ceil(clip * cam["K"][0, 0] / nearest)) + 2 if nearest > 0 else None)
    distances, loose = _hull_distances(masks, loose, reaches, coverages)
    total = int(np.prod(grid.shape))
    out = np.empty(total)
    for start in range(0, total, chunk):
        index = np.arange(start, min(total, start + chunk))
        out[index] = _hull_values(grid.points(index), cams, distances, dissent=dissent, loose=loose)
    out = np.minimum(out, clip)
    _close_box(grid, out, clip)
    return out


def settle_silhouette_holes(cams, masks, resolution=128, rays_per_view=4000):
    """The silhouettes with the holes that the other photos say are figure filled in.

    A pale patch of paint (or a highlight, a dark crevice on a black backdrop) can be the
    backdrop's colour: its silhouette then has a hole there, and the hull a tunnel through the
    figure along that photo's rays. A gap between an arm and the body is a hole too, and must stay
    open. The other photos tell them apart: a see-through gap is empty space that other views see
    through as well, while behind a patch of paint lies the figure, which the others see as solid
    from their own directions. So a hole is filled when most of its rays (two thirds) pass at
    least two voxels through the hull of the other photos (each photo's own holes carve only across
    it, not along another's rays). Bays (the same gaps open to the outline) are left: with 16
    photos, filling those narrower than 2 % of the diagonal added junk on the turntable."""
    from scipy import ndimage

    grid = figure_grid(cams, masks, resolution)
    X = grid.points()
    carved = np.zeros(len(X), dtype=np.int32)   # how many views see each voxel outside their silhouette
    carver = np.full(len(X), -1, dtype=np.int32)
    for index, (cam, mask) in enumerate(zip(cams, masks)):
        outside = _depth_at(cam, (~mask).astype(np.float32), X, 1)[0] == 1  # out of the frame: NaN, no say
        carved += outside
        carver[outside] = index
    settled = []
    shape = np.array(grid.shape)
    for index, (cam, mask) in enumerate(zip(cams, masks)):
        labels, count = ndimage.label(ndimage.binary_fill_holes(mask) & ~mask)
        if not count:
            settled.append(mask)
            continue
        others = (carved == 0) | ((carved == 1) & (carver == index))
        u, v, rays = _rays_through(cam, labels > 0, rays_per_view)
        C = _centre(cam)
        reach = np.linalg.norm(grid.corners() - C, axis=1)
        scale = np.linalg.norm(rays, axis=1)
        inside = np.zeros(len(u), dtype=np.int32)   # half-voxel steps through the others' hull
        for depth in np.arange(reach.min(), reach.max(), 0.5 * grid.spacing):
            q = np.rint((C + rays * (depth / scale)[:, None] - grid.origin) / grid.spacing).astype(np.int64)
            ok = ((q >= 0) & (q < shape)).all(axis=1)
            hit = np.flatnonzero(ok)
            inside[hit] += others[q[ok, 0] + shape[0] * (q[ok, 1] + shape[1] * q[ok, 2])]
        region = labels[v, u]
        solid = np.bincount(region, inside >= 4, count + 1) / np.maximum(np.bincount(region, None, count + 1), 1)
        settled.append(mask | np.isin(labels, np.flatnonzero(solid >= 2 / 3)))
    return settled


def _rays_through(cam, pixels, most):
    """Columns, rows and rays of the ``True`` pixels of an image, at most ``most`` of them (evenly
    picked)."""
    v, u = np.nonzero(pixels)
    if len(u) > most:
        pick = np.linspace(0, len(u) - 1, most).astype(np.int64)
        u, v = u[pick], v[pick]
    return u, v, pixel_rays(cam, u + 0.5, v + 0.5)


def ground_height(grid, hull, cams, masks, up, rays_per_view=1500):
    """Height (along ``up``) of the ground the figure stands on, or None when the photos show none.

    A silhouette's edge is where a ray grazes the figure, and where that ray first enters the hull
    is a point of the figure's own surface (or of a shadow it casts: both lie on the ground at its
    feet). Below the ground no ray grazes anything: the hull there is a cone that no photo can
    carve (the soles hide it from every camera above them). So the ground is the lowest height where
    the rims are dense (per voxel of height, a quarter of the densest band in the figure's lower
    half) and come from three views or more: the soles' edges and the outlines of the shadows
    round them make such a band; a ray that slips past them into the cone below is a sparse one.
    For a figure resting on a rounded bottom it is the lowest rims the cameras see."""
    from scipy.ndimage import binary_erosion

    heights, views = [], []
    for index, (cam, mask) in enumerate(zip(cams, masks)):
        edge = mask & ~binary_erosion(mask)
        edge[:2], edge[-2:], edge[:, :2], edge[:, -2:] = False, False, False, False  # the frame is no rim
        _, _, rays = _rays_through(cam, edge, rays_per_view)
        C = _centre(cam)
        depth = _hull_entry(C, rays, grid, hull)
        hit = np.isfinite(depth)
        heights.append((C + rays[hit] * depth[hit, None]) @ up)
        views.append(np.full(hit.sum(), index))
    heights, views = np.concatenate(heights), np.concatenate(views)
    if len(heights) == 0:
        return None
    order = np.argsort(heights)
    heights, views = heights[order], views[order]
    count = np.searchsorted(heights, heights + grid.spacing, side="right") - np.arange(len(heights))
    lower = heights < np.median(heights)
    dense = count >= 0.25 * count[lower].max(initial=0)
    for start in np.flatnonzero(dense):
        if len(np.unique(views[start:start + count[start]])) >= 3:
            return float(heights[start])
    return None


def ground_plane(grid, hull, cams, masks):
    """The ground the figure stands on as (up, height) (``ground_height``, along the camera ring's
    up axis), or None when the cameras form no ring, some look from below (the figure does not
    stand on anything they could not see through), or the photos show no ground."""
    from .camera import ring_up_axis

    centres = np.array([_centre(c) for c in cams])
    try:
        up = ring_up_axis(centres, [-c["R"][1] for c in cams])
    except EStopError:
        return None
    ground = ground_height(grid, hull, cams, masks, up)
    if ground is None or (centres @ up).min() <= ground:  # a camera under the ground would see nothing
        return None
    return up, ground


def cut_below_ground(grid, hull, plane):
    """The hull above the ground ``plane`` (up, height): the cone under its soles cut away."""
    up, ground = plane
    steps = [up[k] * np.arange(n) for k, n in enumerate(grid.shape)]  # the height per voxel, x fastest
    height = (grid.origin @ up + grid.spacing * (steps[0][None, None] + steps[1][None, :, None]
                                                 + steps[2][:, None, None])).ravel()
    # the hull intersected with the half-space above the ground
    return np.maximum(hull, np.minimum(ground - height, 10 * grid.spacing))


def _onto_plane(cam, u, v, plane):
    """The points of the plane (up, height) that pixels ``u``, ``v`` (array coordinates) see;
    NaN where their ray does not meet it in front of the camera."""
    up, height = plane
    rays = pixel_rays(cam, u + 0.5, v + 0.5)
    C = _centre(cam)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = (height - C @ up) / (rays @ up)
    return C + rays * np.where(depth > 0, depth, np.nan)[:, None]


def _grey_at(cam, grey, X):
    """A photo's grey at points ``X``, and whether it sees them (in front, inside the frame)."""
    u, v, _, seen = _project_into(cam, X, grey.shape)
    values = np.zeros(len(X), dtype=np.float32)
    values[seen] = _bilinear_inside(grey, u[seen], v[seen])
    return values, seen


def _patch_ncc(a, b):
    """Correlation of patches (rows)."""
    a, b = a - a.mean(axis=1, keepdims=True), b - b.mean(axis=1, keepdims=True)
    return (a * b).sum(axis=1) / np.maximum(np.sqrt((a * a).sum(axis=1) * (b * b).sum(axis=1)), 1e-9)


def ground_pixels(cams, images, masks, plane, spacing, neighbours=8, window=5, min_ncc=0.8, min_texture=0.04):
    """The silhouettes' pixels that show a patterned ground (the turntable mat of ``core.mat``, a
    patterned table), per photo, and the ground plane settled on it; None when the ground shows
    no texture. Its textured pixels are found here, its plain blobs by ``_mat_by_colour``.

    What lies on the ground plane looks the same from every camera once each photo is mapped onto
    that plane: the plane's homography carries one photo's patch onto another's. The figure stands
    off the plane, so the mapping shifts and distorts its patches (parallax), and a view whose ray
    to the ground point passes through the figure sees the figure there, not the ground. So a pixel
    is ground when its patch (``window`` pixels square) has texture (a grey spread of
    ``min_texture``), correlates (``min_ncc``) with the mapped patch of at least two of its
    ``neighbours`` nearest photos, and its own value agrees there too (a figure's pixel at the edge
    of a patch of mat is no mat). Plain clay has no texture, so no pixel of it is taken: a pixel
    wrongly taken would carve its whole ray out of the hull.
    The plane's height (``ground_height`` finds it from the rims to a voxel or two; the turntable's
    thickness shows as a rim too) is first swept, in half voxels ``spacing``, to where most of a
    sample of textured patches agree."""
    from scipy.ndimage import binary_opening, uniform_filter

    up, height = plane
    focus = _focus(cams)
    greys = [_grey(image) for image in images]
    # the nearest photos, out to the side: those beside a photo often see the ground behind the figure's legs hidden
    others = [_neighbours(i, cams, neighbours, focus, max_angle=90.0) for i in range(len(cams))]
    boxes = []  # per photo: the silhouette's bounds (with a margin for the patches) and its texture there
    for grey, mask in zip(greys, masks):
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        r0, r1 = max(rows[0] - window, 0), min(rows[-1] + window + 1, mask.shape[0])
        c0, c1 = max(cols[0] - window, 0), min(cols[-1] + window + 1, mask.shape[1])
        a = grey[r0:r1, c0:c1]
        spread = np.sqrt(np.maximum(uniform_filter(a * a, window) - uniform_filter(a, window) ** 2, 0))
        boxes.append(((r0, r1, c0, c1), spread))

    r = window // 2
    d = np.arange(-r, r + 1)
    du, dv = np.meshgrid(d, d)

    def share(offset, views):  # of a sample of textured pixels, the part that two photos confirm
        agreeing = total = 0
        for i in views:
            (r0, r1, c0, c1), spread = boxes[i]
            v, u = np.nonzero(masks[i][r0:r1, c0:c1] & (spread >= min_texture))
            inner = (u + c0 >= r) & (v + r0 >= r) & (u + c0 < masks[i].shape[1] - r) & (v + r0 < masks[i].shape[0] - r)
            u, v = u[inner] + c0, v[inner] + r0
            pick = np.linspace(0, len(u) - 1, min(len(u), 1500)).astype(np.int64) if len(u) else []
            U, W = u[pick, None] + du.ravel(), v[pick, None] + dv.ravel()
            X = _onto_plane(cams[i], U.ravel().astype(float), W.ravel().astype(float), (up, height + offset))
            a = greys[i][W, U]
            found = np.zeros(len(pick), dtype=np.int32)
            for j in others[i]:
                b, seen = _grey_at(cams[j], greys[j], X)
                found += seen.reshape(U.shape).all(axis=1) & (_patch_ncc(a, b.reshape(U.shape)) >= min_ncc)
            agreeing, total = agreeing + (found >= 2).sum(), total + len(pick)
        return agreeing / max(total, 1)

    views = np.unique(np.linspace(0, len(cams) - 1, min(len(cams), 6)).astype(int))
    offsets = list(spacing * np.arange(-4.0, 4.01, 0.5))
    scores = [share(o, views) for o in offsets]
    best = offsets[int(np.argmax(scores))]
    for o in (best - 0.25 * spacing, best + 0.25 * spacing):
        offsets.append(o)
        scores.append(share(o, views))
    # on the mat 85 % of the sample agree; without one, 17-19 % (the outline's and the shadows' edges at the feet)
    if max(scores) < 0.5:
        return None
    plane = (up, height + offsets[int(np.argmax(scores))])

    flat = []
    for i, mask in enumerate(masks):
        (r0, r1, c0, c1), spread = boxes[i]
        v, u = np.mgrid[r0:r1, c0:c1]
        X = _onto_plane(cams[i], u.ravel().astype(float), v.ravel().astype(float), plane)
        a = greys[i][r0:r1, c0:c1]
        mean_a = uniform_filter(a, window)
        agree = np.zeros(a.shape, dtype=np.int32)
        for j in others[i]:  # the patches' correlations, by box filters
            b, seen = _grey_at(cams[j], greys[j], X)
            b, seen = b.reshape(a.shape), seen.reshape(a.shape).astype(np.float32)
            whole = uniform_filter(seen, window) > 1 - 1e-4  # the patch's every pixel seen in photo j
            mean_b = uniform_filter(b, window)
            spread_b = np.sqrt(np.maximum(uniform_filter(b * b, window) - mean_b ** 2, 0))
            product = spread * spread_b
            covariance = uniform_filter(a * b, window) - mean_a * mean_b
            centre = np.abs((a - mean_a) * spread_b - (b - mean_b) * spread) < 0.5 * product
            agree += whole & (covariance >= min_ncc * product) & centre
        # thin slivers along the figure's outline are its own pixels, seen against the mat behind
        ground = binary_opening((spread >= min_texture) & (agree >= 2), structure=np.ones((3, 3), dtype=bool))
        full = np.zeros_like(mask)
        full[r0:r1, c0:c1] = ground
        flat.append(mask & full)
    return _mat_by_colour(cams, images, masks, flat, plane, others), plane


def _colour_features(rgb):
    """Log chromaticity and half the log brightness of uint8 colours (..., 3): shading scales a
    matte surface's three channels alike, so its chromaticity stays while its brightness spreads."""
    logs = np.log(np.asarray(rgb, dtype=np.float32) / 255.0 + 0.02)
    return np.stack([logs[..., 0] - logs[..., 1], logs[..., 2] - logs[..., 1], 0.5 * logs.mean(axis=-1)], axis=-1)


def _mat_by_colour(cams, images, masks, flat, plane, others, sample=8000, tolerance=0.15, min_agreeing=1, band=3):
    """Per photo, the mat's pixels: the textured ones (``flat``) without the figure's own, and its
    plain blobs, which the patches cannot tell (they match at any depth).

    Colour tells the mat from the figure: the mat's colours are those of its textured pixels, the
    figure's those of silhouette pixels whose ray meets the ground outside the mat (or not at all),
    which cannot be mat. A colour is mat-like when it is less than half as far from the mat's
    nearest as from the figure's (and not within half the ``tolerance`` of it).
    - Where a foot meets the mat the patches straddle both; the foot's pixels are so near the
      ground that they map onto themselves and pass as ground, and would carve the soles from every
      view. So a textured pixel within ``band`` pixels of figure-coloured ones stays figure unless
      its own colour is mat-like.
    - A mat-like pixel is plain ground when at least ``min_agreeing`` of its ``others`` show its
      colour (within ``tolerance``) where its ray meets the plane (one: between two legs few other
      photos see the same ground). They carve as the backdrop does: a narrow gap between two legs
      is seen by too few photos for a consensus. So a part of the figure painted in a colour of the
      mat and close to the ground (shoes), which no photo shows off the mat, is taken for the mat."""
    from scipy import ndimage
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(0)
    points = []
    for cam, f in zip(cams, flat):
        v, u = np.nonzero(f)
        X = _onto_plane(cam, u.astype(float), v.astype(float), plane)
        points.append(X[np.isfinite(X[:, 0])])
    points = np.concatenate(points)
    if len(points) < 100:
        return flat
    centre = np.median(points, axis=0)
    reach = 1.1 * np.percentile(np.linalg.norm(points - centre, axis=1), 99)
    figure, mat, candidates = [], [], []
    for cam, mask, f, image in zip(cams, masks, flat, images):
        v, u = np.nonzero(mask & ~f)
        X = _onto_plane(cam, u.astype(float), v.astype(float), plane)
        on = np.linalg.norm(X - centre, axis=1) <= reach  # NaN (no ground behind) is off the mat
        figure.append(image[v[~on], u[~on]])
        mat.append(image[f])
        candidates.append((v, u, X, on))

    def pick(colours):
        colours = np.concatenate(colours)
        return colours[rng.choice(len(colours), min(len(colours), sample), replace=False)]

    figure, mat = pick(figure), pick(mat)
    if len(figure) < 100 or len(mat) < 100:
        return flat
    figure_tree, mat_tree = cKDTree(_colour_features(figure)), cKDTree(_colour_features(mat))

    def mat_like(colours):
        features = _colour_features(colours)
        return figure_tree.query(features)[0] > np.maximum(2 * mat_tree.query(features)[0], 0.5 * tolerance), features

    found = []
    for i, (v, u, X, on) in enumerate(candidates):
        like, features = mat_like(images[i][v, u])
        figure_coloured = np.zeros_like(masks[i])
        figure_coloured[v[~like], u[~like]] = True
        rows, cols = np.nonzero(flat[i] & ndimage.binary_dilation(figure_coloured, _disk(band)))
        figure_own = ~mat_like(images[i][rows, cols])[0]
        mat_pixels = flat[i].copy()
        mat_pixels[rows[figure_own], cols[figure_own]] = False
        chosen = like & on
        v, u, X, features = v[chosen], u[chosen], X[chosen], features[chosen]
        agree = np.zeros(len(v), dtype=np.int32)
        for j in others[i]:
            uj, vj, _, seen = _project_into(cams[j], X, masks[j].shape)
            seen = np.flatnonzero(seen)
            there = _colour_features(images[j][np.rint(vj[seen]).astype(np.int64), np.rint(uj[seen]).astype(np.int64)])
            agree[seen] += np.linalg.norm(there - features[seen], axis=1) < tolerance
        mat_pixels[v[agree >= min_agreeing], u[agree >= min_agreeing]] = True
        found.append(mat_pixels)
    return found


def _close_box(grid, values, outside):
    nx, ny, nz = grid.shape
    v = values.reshape(nz, ny, nx)
    v[0], v[-1], v[:, 0], v[:, -1], v[:, :, 0], v[:, :, -1] = (outside,) * 6


# --- stereo --------------------------------------------------------------------------------------

def _downsample(image, scale):
    if scale == 1:
        return image.astype(np.float32)
    h, w = (image.shape[0] // scale) * scale, (image.shape[1] // scale) * scale
    shape = (h // scale, scale, w // scale, scale) + image.shape[2:]
    return image[:h, :w].reshape(shape).mean(axis=(1, 3)).astype(np.float32)


def _grey(image):
    return np.asarray(image, dtype=np.float32) @ np.array([0.299, 0.587, 0.114], dtype=np.float32) / 255.0


def _neighbours(index, cams, count, focus, min_angle=4.0, max_angle=45.0):
    directions = np.array([_centre(c) - focus for c in cams])
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    angles = np.degrees(np.arccos(np.clip(directions @ directions[index], -1, 1)))
    order = [j for j in np.argsort(angles) if j != index and min_angle <= angles[j] <= max_angle]
    return order[:count]


def stereo_pixel_scale(cams, grid):
    """The depth-map scale (photo pixels per depth pixel) that makes a depth pixel nearest to half
    a voxel wide (by ratio) where the figure stands, in the median photo. Coarser maps lose what
    the voxels hold: the painted booth figure at 480x360, a voxel 1.9 photo pixels, scores 0.160 %
    Chamfer at scale 2 and 0.141 % at scale 1. Finer ones add time and, with the 7-pixel window
    covering less of the surface, false matches: the painted clay figure at 1024x768 (4.2 photo
    pixels a voxel) scores 0.189 % at scale 2 and at scale 1 in 2.4x the time; the Middlebury
    temple's (3.0) stereo loses 0.0015 IoU at scale 1 against scale 2."""
    pixels = np.median([c["K"][0, 0] * grid.spacing / _project(c, grid.centre[None])[2][0] for c in cams])
    scales = np.arange(1, max(1, int(pixels)) + 1)
    return int(scales[np.argmin(np.abs(np.log(pixels / (2.0 * scales))))])


def plane_sweep_depth(index, cams, images, masks, grid, hull, options, s):
    """Depth map of photo ``index`` (at 1/``s`` of its size, NaN where unknown) by a plane sweep
    whose range per pixel starts where the pixel's ray enters the visual hull."""
    from scipy.ndimage import uniform_filter

    cam = cams[index]
    others = _neighbours(index, cams, options.neighbours, grid.centre)
    ref = _downsample(_grey(images[index]), s)
    mask = _downsample(masks[index].astype(np.float32), s) > 0.5
    h, w = ref.shape
    depth = np.full((h, w), np.nan, dtype=np.float32)
    if not others or not mask.any():
        return depth
    rows, cols = np.nonzero(mask)
    r0, r1 = max(rows.min() - 4, 0), min(rows.max() + 5, h)
    c0, c1 = max(cols.min() - 4, 0), min(cols.max() + 5, w)
    crop = (slice(r0, r1), slice(c0, c1))
    sub = mask[crop]
    pr, pc = np.nonzero(sub)
    # rays through the centres of the chosen pixels, in K's pixel coordinates
    u = (pc + c0 + 0.5) * s
    v = (pr + r0 + 0.5) * s
    rays = pixel_rays(cam, u, v)
    C = _centre(cam)
    entry = _hull_entry(C, rays, grid, hull)
    ok = np.isfinite(entry)
    rays, entry, pr, pc = rays[ok], entry[ok], pr[ok], pc[ok]
    if not len(entry):
        return depth
    diagonal = grid.spacing * np.linalg.norm(grid.shape)
    offsets = np.linspace(-grid.spacing, options.hollow_depth * diagonal, options.depth_samples)
    size = 7
    shape = sub.shape
    I = ref[crop]
    mean_i = uniform_filter(I, size)
    var_i = uniform_filter(I * I, size) - mean_i ** 2
    grey_others = [_downsample(_grey(images[j]), s) for j in others]
    scores = np.full((len(offsets), len(entry)), -1.0, dtype=np.float32)
    for k, offset in enumerate(offsets):
        z = entry + offset
        X = C + rays * z[:, None]
        in_hull = grid.sample(hull, X) < grid.spacing
        per_view = []
        for j, J_image in zip(others, grey_others):
            uj, vj, zj = _project(cams[j], X, s)
            sampled = _sample_image(J_image, uj, vj, cval=np.nan)
            valid = np.isfinite(sampled) & (zj > 0)
            J = np.zeros(shape, dtype=np.float32)
            J[pr, pc] = np.where(valid, sampled, 0.0)
            weight = np.zeros(shape, dtype=np.float32)
            weight[pr, pc] = valid
            mean_w = uniform_filter(weight, size)
            mean_j = uniform_filter(J, size)
            mean_jj = uniform_filter(J * J, size)
            mean_ij = uniform_filter(I * J, size)
            cov = mean_ij - mean_i * mean_j
            var_j = mean_jj - mean_j ** 2
            ncc = cov / np.sqrt(np.maximum(var_i * var_j, 1e-10))
            ncc[mean_w < 0.9] = -1.0  # the window leaves the other photo or the figure
            per_view.append(ncc[pr, pc])
        per_view = np.sort(np.array(per_view), axis=0)
        best = per_view[-min(2, len(per_view)):].mean(axis=0)  # the best two views: robust to occlusion
        scores[k] = np.where(in_hull, best, -1.0)
    k = np.argmax(scores, axis=0)
    columns = np.arange(len(k))
    best = scores[k, columns]
    inner = (k > 0) & (k < len(offsets) - 1)
    a = scores[np.maximum(k - 1, 0), columns]
    c = scores[np.minimum(k + 1, len(offsets) - 1), columns]
    denominator = a - 2 * best + c
    shift = np.where(inner & (denominator < 0), 0.5 * (a - c) / np.where(denominator < 0, denominator, -1), 0.0)
    z = entry + np.interp(k + np.clip(shift, -0.5, 0.5), np.arange(len(offsets)), offsets)
    # a depth is trusted only where the window has texture of its own and one depth clearly wins: on
    # plain clay the shading is a smooth ramp, which matches itself at every depth of the sweep
    away = np.abs(np.arange(len(offsets))[:, None] - k[None, :]) > 2
    runner_up = np.where(away, scores, -1.0).max(axis=0)
    texture = np.sqrt(np.maximum(var_i[pr, pc], 0.0))
    good = (best >= options.min_ncc) & (best - runner_up >= options.min_margin) & (texture >= options.min_texture)
    depth[pr[good] + r0, pc[good] + c0] = z[good]
    return depth


def consistent_depths(cams, depths, scale, tolerance, min_agreeing=2, neighbours=4):
    """The depth maps with every depth removed that fewer than ``min_agreeing`` of the nearest
    ``neighbours`` other maps agree with (the point it makes lands within ``tolerance`` of their
    depth there): a false match is rarely made twice, from other viewpoints, at the same place."""
    focus = _focus(cams)
    out = []
    for i, (cam, depth) in enumerate(zip(cams, depths)):
        rows, cols = np.nonzero(np.isfinite(depth))
        if not len(rows):
            out.append(depth)
            continue
        rays = pixel_rays(cam, (cols + 0.5) * scale, (rows + 0.5) * scale)
        X = _centre(cam) + rays * depth[rows, cols][:, None]
        agree = np.zeros(len(X), dtype=np.int32)
        for j in _neighbours(i, cams, neighbours, focus, max_angle=60.0):
            dj, zj = _depth_at(cams[j], depths[j], X, scale)
            agree += np.abs(dj - zj) < tolerance
        kept = np.full_like(depth, np.nan)
        keep = agree >= min_agreeing
        kept[rows[keep], cols[keep]] = depth[rows[keep], cols[keep]]
        out.append(kept)
    return out


def _depth_range(cams, grid):
    """The nearest and farthest camera depth of the grid's box over all cameras."""
    z = np.array([(grid.corners() @ c["R"].T + c["t"])[:, 2] for c in cams])
    return max(z.min(), 1e-6 * z.max()), z.max()


def _hull_entry(C, rays, grid, hull, steps=160):
    """Depth at which each ray first enters the hull (linear between samples), inf if never."""
    distances = np.linalg.norm(grid.corners() - C, axis=1)
    scale = np.linalg.norm(rays, axis=1)
    near, far = distances.min() / scale, distances.max() / scale
    entry = np.full(len(rays), np.inf)
    marching = np.arange(len(rays))  # the rays that have not entered yet: only they are sampled on
    previous = None
    for i in range(steps + 1):
        z = near[marching] + (far[marching] - near[marching]) * i / steps
        value = grid.sample(hull, C + rays[marching] * z[:, None])
        if previous is not None:
            first = (value < 0) & (previous[1] >= 0)
            f = previous[1][first] / (previous[1][first] - value[first])
            entry[marching[first]] = previous[0][first] + f * (z[first] - previous[0][first])
            marching, z, value = marching[~first], z[~first], value[~first]
        previous = (z, value)
    return entry


def fuse_depths(grid, field_, cams, depths, scale, min_views=3, chunk=1 << 20):
    """Truncated signed distance fusion of the depth maps, kept inside the hull (``field_``:
    the hull's truncated field, positive outside, in units of the truncation). Only voxels that
    ``min_views`` depth maps see are carved: with few photos far apart (8 around the Middlebury
    temple), one or two maps' mismatches would otherwise punch holes the hull does not have.
    A map's distance along its ray is taken along the hull's normal (times their cosine), where
    the hull's field has one: the ray's is longer by 1/cos, and the larger of that steeper field
    and the hull's moved the zero level a tenth of a voxel inward where the two agree, which made
    the stereo of booth figures with nothing to carve up to 0.6 % worse than their hull."""
    tau = grid.truncation
    candidates = np.flatnonzero(field_ < 1.0)
    fused = field_.copy()
    nx, ny, nz = grid.shape
    normals = np.stack(np.gradient(field_.reshape(nz, ny, nx).astype(np.float32))[::-1], axis=-1).reshape(-1, 3)
    for start in range(0, len(candidates), chunk):
        index = candidates[start:start + chunk]
        X = grid.points(index)
        n = normals[index].astype(np.float64)
        length = np.linalg.norm(n, axis=1)
        flat = length < 1e-9  # inside the truncation's clip: no surface near to take the normal of
        n /= np.where(flat, 1.0, length)[:, None]
        total = np.zeros(len(index))
        weight = np.zeros(len(index))
        for cam, depth in zip(cams, depths):
            d, z = _depth_at(cam, depth, X, scale)
            ray = X - _centre(cam)
            per_depth = np.where(flat, np.linalg.norm(ray, axis=1), np.abs(np.einsum("ij,ij->i", ray, n)))
            sdf = (d - z) * per_depth / np.maximum(z, 1e-12)
            use = np.isfinite(sdf) & (sdf > -tau)
            total[use] += np.minimum(sdf[use], tau) / tau
            weight[use] += 1.0
        seen = weight >= min_views
        fused[index[seen]] = np.maximum(total[seen] / weight[seen], field_[index[seen]])
    _close_box(grid, fused, 1.0)
    return fused


# --- surface and colour --------------------------------------------------------------------------

def surface_from_field(grid, values, poisson_depth=9):
    """The field's zero level (marching cubes), re-surfaced by screened Poisson from its oriented
    points, trimmed where the points are thin, largest component kept."""
    import igl
    import pymeshlab

    nx, ny, nz = grid.shape
    V, F, _ = igl.marching_cubes(values.astype(np.float64), grid.points(), nx, ny, nz, 0.0)
    if len(F) == 0:
        raise EStopError("No surface came out of the photos: check the silhouette threshold and the cameras.")
    F = F.astype(np.int64)
    N = igl.per_vertex_normals(V, F)
    if np.einsum("ij,ij->", V - V.mean(axis=0), N) < 0:  # outward normals, whatever igl's orientation
        N, F = -N, F[:, ::-1].copy()
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, v_normals_matrix=N))
    ms.generate_surface_reconstruction_screened_poisson(depth=poisson_depth, samplespernode=1.5, pointweight=4.0)
    quality = ms.current_mesh().vertex_scalar_array()
    # where the surface was extrapolated far from any point (density well below the typical)
    ms.compute_selection_by_condition_per_vertex(condselect=f"q < {0.25 * np.median(quality)}")
    ms.meshing_remove_selected_vertices()
    ms.meshing_remove_connected_component_by_face_number(mincomponentsize=ms.current_mesh().face_number() // 4)
    ms.meshing_remove_unreferenced_vertices()
    m = ms.current_mesh()
    return m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)


def vertex_colours(V, F, cams, images):
    """Per vertex, the colour (sRGB in [0, 1], as in the photos) from the photo that sees it most
    squarely."""
    import igl

    return photo_colours(V, igl.per_vertex_normals(V, F), cams, images, zbuffer_scale=4)


def photo_colours(P, N, cams, images, zbuffer_scale=2):
    """Per surface point ``P`` (dense enough to hide what lies behind it) with normal ``N``: the
    colour from the photo that sees it most squarely; a point hidden behind another part of the
    surface in a photo is not coloured from it."""
    best = np.full(len(P), -np.inf)
    colours = np.full((len(P), 3), 0.5)
    extent = np.linalg.norm(P.max(axis=0) - P.min(axis=0))
    for cam, image in zip(cams, images):
        u, v, z, inside = _project_into(cam, P, image.shape)
        h, w = image.shape[:2]
        iu = (u[inside] / zbuffer_scale).astype(np.int64)
        iv = (v[inside] / zbuffer_scale).astype(np.int64)
        buffer = np.full((h // zbuffer_scale + 1, w // zbuffer_scale + 1), np.inf)
        np.minimum.at(buffer, (iv, iu), z[inside])
        visible = np.zeros(len(P), dtype=bool)
        visible[inside] = z[inside] <= buffer[iv, iu] + 0.01 * extent
        view = _centre(cam) - P
        facing = np.einsum("ij,ij->i", N, view) / np.linalg.norm(view, axis=1)
        take = visible & (facing > best)
        if take.any():
            for channel in range(3):
                colours[take, channel] = _sample_image(image[..., channel].astype(np.float32), u[take], v[take]) / 255.0
            best[take] = facing[take]
    return np.clip(colours, 0.0, 1.0)
