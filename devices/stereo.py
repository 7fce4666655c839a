"""Side-by-side stereo on the CPU: calibration files, rectification and OpenCV stereo matching.

A ZED or ZED Mini is a UVC camera that streams both eyes side by side (left half, right half);
so are many cheap USB stereo cameras. Given the pair's calibration, this module rectifies both
eyes into a common image plane and matches them with OpenCV (semi-global matching by default),
turning disparity d into depth z = f * B / d in metres aligned to the rectified left image.

Two calibration formats are read:
- Stereolabs' factory file `SN<serial>.conf` (INI): `[LEFT_CAM_<RES>]` / `[RIGHT_CAM_<RES>]`
  with fx, fy, cx, cy, k1, k2, p1, p2, k3 per resolution (2K, FHD, HD, VGA), and `[STEREO]`
  with `Baseline` (mm), `TY`, `TZ` (mm) and the rotation vector (`RX_<RES>`, `CV_<RES>`,
  `RZ_<RES>`, radians) between the eyes.
- OpenCV's stereo calibration (YAML written by cv2.FileStorage, as `assist calibrate` does):
  `image_width`, `image_height` (one eye), `K1`, `D1`, `K2`, `D2`, `R`, `T` (metres).

Both mean the same thing: a point X_l in left-camera coordinates is X_r = R @ X_l + T in the
right camera's (`cv2.stereoCalibrate`'s convention; T = (-B, 0, 0) for an ideal pair).
"""

from __future__ import annotations

import configparser
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from devices.frame import Intrinsics
from devices.profiles import Stereo

#: Per-eye image size of each ZED resolution, as named in the calibration file's sections.
ZED_RESOLUTIONS: dict[str, tuple[int, int]] = {
    "2K": (2208, 1242),
    "FHD": (1920, 1080),
    "HD": (1280, 720),
    "VGA": (672, 376),
}


class CalibrationError(ValueError):
    """A calibration file is missing, unreadable or does not fit the camera; one line."""


@dataclass(frozen=True)
class StereoCalibration:
    """Both eyes' intrinsics and distortion and the pose of the right eye.

    size: one eye's (width, height) in pixels; K1, K2: 3x3 float64 camera matrices; D1, D2:
    distortion coefficients (OpenCV order k1, k2, p1, p2, k3); R: 3x3 rotation and T: (3,)
    translation in metres taking left-camera coordinates to right-camera ones.
    """

    size: tuple[int, int]
    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    source: str = ""

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.T))

    def scaled(self, width: int, height: int) -> StereoCalibration:
        """The calibration of both eyes resized to width x height (same aspect, pixel centres kept)."""
        w0, h0 = self.size
        if abs(width / w0 - height / h0) > 0.01 * width / w0:
            raise CalibrationError(
                f"{self.source}: calibrated for {w0}x{h0} per eye, the camera gives "
                f"{width}x{height} (another aspect ratio; calibrate this resolution)"
            )
        sx, sy = width / w0, height / h0

        def scale(K: np.ndarray) -> np.ndarray:
            out = K.copy()
            out[0, 0] *= sx
            out[1, 1] *= sy
            out[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
            out[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
            return out

        return replace(self, size=(width, height), K1=scale(self.K1), K2=scale(self.K2))


def _matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def zed_resolution(eye_width: int) -> str:
    """The ZED resolution name (VGA, HD, FHD, 2K) of one eye's width."""
    for name, (w, _) in ZED_RESOLUTIONS.items():
        if w == eye_width:
            return name
    known = ", ".join(f"{n} {w}x{h}" for n, (w, h) in ZED_RESOLUTIONS.items())
    raise CalibrationError(f"an eye {eye_width} pixels wide is no ZED resolution ({known})")


def read_zed_conf(path: Path | str, resolution: str) -> StereoCalibration:
    """One resolution's calibration from a Stereolabs `SN<serial>.conf` factory file."""
    path = Path(path)
    parser = configparser.ConfigParser()
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
        parser.read_string(text, source=str(path))
    except (OSError, UnicodeDecodeError, configparser.Error) as exc:
        raise CalibrationError(f"{path}: not a readable ZED calibration file ({exc})") from None

    def number(section: str, key: str, default: float | None = None) -> float:
        if not parser.has_section(section):
            have = ", ".join(parser.sections()) or "none"
            raise CalibrationError(f"{path}: no [{section}] section (sections: {have})")
        raw = parser.get(section, key, fallback=None)
        if raw is None:
            if default is not None:
                return default
            raise CalibrationError(f"{path}: [{section}] has no '{key}'")
        try:
            value = float(raw)
        except ValueError:
            raise CalibrationError(f"{path}: [{section}] {key} = '{raw}' is not a number") from None
        if not math.isfinite(value):
            raise CalibrationError(f"{path}: [{section}] {key} = {raw} is not finite")
        return value

    def eye(side: str) -> tuple[np.ndarray, np.ndarray]:
        s = f"{side}_CAM_{resolution}"
        K = _matrix(*(number(s, k) for k in ("fx", "fy", "cx", "cy")))
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise CalibrationError(f"{path}: [{s}] focal lengths must be positive")
        D = np.array([number(s, k, 0.0) for k in ("k1", "k2", "p1", "p2", "k3")])
        return K, D

    K1, D1 = eye("LEFT")
    K2, D2 = eye("RIGHT")
    baseline_mm = number("STEREO", "Baseline")
    if not 1.0 <= baseline_mm <= 1000.0:
        raise CalibrationError(
            f"{path}: [STEREO] Baseline = {baseline_mm} mm; expected 1 to 1000 mm"
        )
    T = np.array([-baseline_mm, number("STEREO", "TY", 0.0), number("STEREO", "TZ", 0.0)]) / 1000
    rvec = np.array(
        [number("STEREO", f"{k}_{resolution}", 0.0) for k in ("RX", "CV", "RZ")], np.float64
    )
    R, _ = cv2.Rodrigues(rvec)
    return StereoCalibration(ZED_RESOLUTIONS[resolution], K1, D1, K2, D2, R, T, source=str(path))


def write_zed_conf(path: Path, calibs: dict[str, StereoCalibration]) -> None:
    """Write calibrations by ZED resolution name into a file in Stereolabs' format."""
    lines: list[str] = []
    first = next(iter(calibs.values()))
    for side, (K_attr, D_attr) in (("LEFT", ("K1", "D1")), ("RIGHT", ("K2", "D2"))):
        for res, c in calibs.items():
            K, D = getattr(c, K_attr), getattr(c, D_attr)
            lines.append(f"[{side}_CAM_{res}]")
            lines += [
                f"fx={K[0, 0]:.6f}",
                f"fy={K[1, 1]:.6f}",
                f"cx={K[0, 2]:.6f}",
                f"cy={K[1, 2]:.6f}",
            ]
            coeffs = np.zeros(5)
            coeffs[: min(5, D.size)] = D.ravel()[:5]
            lines += [
                f"{k}={v:.8g}" for k, v in zip(("k1", "k2", "p1", "p2", "k3"), coeffs, strict=True)
            ]
            lines.append("")
    T = first.T * 1000.0
    lines += ["[STEREO]", f"Baseline={-T[0]:.6f}", f"TY={T[1]:.6f}", f"TZ={T[2]:.6f}"]
    for res, c in calibs.items():
        rvec = cv2.Rodrigues(c.R)[0].ravel()
        lines += [f"CV_{res}={rvec[1]:.8g}", f"RX_{res}={rvec[0]:.8g}", f"RZ_{res}={rvec[2]:.8g}"]
    path.write_text("\n".join(lines) + "\n")


def read_opencv_yaml(path: Path | str) -> StereoCalibration:
    """A stereo calibration in OpenCV FileStorage YAML (what `assist calibrate` writes)."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: no such calibration file")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        raise CalibrationError(f"{path}: not an OpenCV YAML file ({exc.err})") from None
    try:

        def mat(key: str, shape: tuple[int, ...]) -> np.ndarray:
            node = fs.getNode(key)
            value = None if node.empty() else node.mat()
            if value is None:
                raise CalibrationError(f"{path}: no '{key}' matrix (expected {shape})")
            value = np.asarray(value, np.float64)
            if value.size != int(np.prod(shape)) or not np.all(np.isfinite(value)):
                raise CalibrationError(
                    f"{path}: '{key}' is {value.shape}, expected {shape} of finite numbers"
                )
            return value.reshape(shape)

        def integer(key: str) -> int:
            node = fs.getNode(key)
            if node.empty() or not (node.isInt() or node.isReal()):
                raise CalibrationError(f"{path}: no '{key}' (one eye's image size in pixels)")
            value = int(node.real())
            if not 16 <= value <= 8192:
                raise CalibrationError(f"{path}: '{key}' = {value}; expected 16 to 8192 pixels")
            return value

        size = (integer("image_width"), integer("image_height"))
        D1 = np.asarray(fs.getNode("D1").mat(), np.float64).ravel()
        D2 = np.asarray(fs.getNode("D2").mat(), np.float64).ravel()
        return StereoCalibration(
            size,
            mat("K1", (3, 3)),
            D1,
            mat("K2", (3, 3)),
            D2,
            mat("R", (3, 3)),
            mat("T", (3,)),
            source=str(path),
        )
    finally:
        fs.release()


def write_opencv_yaml(path: Path, calib: StereoCalibration, rms_px: float | None = None) -> None:
    """Write a calibration in the YAML `read_opencv_yaml` reads (cv2.FileStorage)."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", calib.size[0])
    fs.write("image_height", calib.size[1])
    for key in ("K1", "D1", "K2", "D2", "R"):
        fs.write(key, np.asarray(getattr(calib, key), np.float64))
    fs.write("T", np.asarray(calib.T, np.float64).reshape(3, 1))
    if rms_px is not None:
        fs.write("rms_reprojection_error_px", float(rms_px))
    fs.release()


def load_calibration(path: Path | str, eye_size: tuple[int, int]) -> StereoCalibration:
    """The calibration in `path` for eyes of `eye_size`: a ZED .conf or an OpenCV YAML/XML."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: no such calibration file")
    if path.suffix.lower() == ".conf":
        calib = read_zed_conf(path, zed_resolution(eye_size[0]))
    else:
        calib = read_opencv_yaml(path)
    return calib if calib.size == eye_size else calib.scaled(*eye_size)


def find_zed_calibration(serial: str | None, folders: list[Path]) -> Path:
    """`SN<serial>.conf` in the first of `folders` holding it (or the only .conf when no serial)."""
    if serial is not None and not re.fullmatch(r"\d{1,12}", serial):
        raise CalibrationError(f"ZED serial '{serial}': expected digits only")
    found: list[Path] = []
    for folder in folders:
        if not folder.is_dir():
            continue
        if serial is not None:
            candidate = folder / f"SN{serial}.conf"
            if candidate.is_file():
                return candidate
        else:
            found += sorted(folder.glob("SN*.conf"))
    where = ", ".join(str(f) for f in folders)
    if serial is None and len(found) == 1:
        return found[0]
    if serial is None and found:
        names = ", ".join(p.name for p in found)
        raise CalibrationError(
            f"several ZED calibration files ({names}); pick one with --calibration or --serial"
        )
    what = f"SN{serial}.conf" if serial else "a SN<serial>.conf"
    raise CalibrationError(
        f"no ZED calibration file: looked for {what} in {where}; pass --calibration FILE "
        "(Stereolabs serves each unit's file at calib.stereolabs.com/?SN=<serial>; see "
        "docs/cameras.md)"
    )


class Rectifier:
    """Undistorts and rectifies both eyes into `out_size` images with aligned rows.

    The rectified left eye keeps the left camera's position, so depth from the pair is aligned
    to it; `intrinsics` are that image's, `baseline_m` the distance between the eyes.
    """

    def __init__(self, calib: StereoCalibration, out_size: tuple[int, int]) -> None:
        R1, R2, P1, P2, _, _, _ = cv2.stereoRectify(
            calib.K1,
            calib.D1,
            calib.K2,
            calib.D2,
            calib.size,
            calib.R,
            calib.T.reshape(3, 1),
            flags=cv2.CALIB_ZERO_DISPARITY,
            alpha=0,
            newImageSize=out_size,
        )
        self.out_size = out_size
        self.maps = [
            cv2.initUndistortRectifyMap(K, D, Rr, P, out_size, cv2.CV_16SC2)
            for K, D, Rr, P in ((calib.K1, calib.D1, R1, P1), (calib.K2, calib.D2, R2, P2))
        ]
        self.intrinsics = Intrinsics(
            out_size[0],
            out_size[1],
            float(P1[0, 0]),
            float(P1[1, 1]),
            float(P1[0, 2]),
            float(P1[1, 2]),
        )
        self.baseline_m = float(abs(P2[0, 3] / P2[0, 0]))
        self.scale = out_size[0] / calib.size[0]

    def left(self, image: np.ndarray) -> np.ndarray:
        """The left eye rectified to `out_size`."""
        return cv2.remap(image, *self.maps[0], cv2.INTER_LINEAR)

    def right(self, image: np.ndarray) -> np.ndarray:
        """The right eye rectified to `out_size`."""
        return cv2.remap(image, *self.maps[1], cv2.INTER_LINEAR)

    def grey_pair(
        self, left: np.ndarray, right: np.ndarray, blur_px: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Both eyes in grey, blurred and rectified to `out_size`, for matching.

        The blur (a Gaussian of `blur_px` pixels of the rectified image) is applied at the eyes'
        own resolution, before rectification shrinks them: shrinking a sharp image folds its
        finest texture into coarser false texture (aliasing), differently in each eye, since
        their pixels sample the scene at other sub-pixel offsets, and matching then locks onto
        it. Blurring first removes that texture; the same blur after shrinking cannot.
        """
        grey = [cv2.cvtColor(e, cv2.COLOR_BGR2GRAY) if e.ndim == 3 else e for e in (left, right)]
        if blur_px > 0:
            sigma = blur_px / self.scale
            grey = [cv2.GaussianBlur(g, (0, 0), sigma) for g in grey]
        return self.left(grey[0]), self.right(grey[1])


#: OpenCV's semi-global matching mode for each `Stereo.sgbm_paths`.
SGBM_PATHS = {
    "hh4": cv2.STEREO_SGBM_MODE_HH4,
    "3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    "hh": cv2.STEREO_SGBM_MODE_HH,
}


#: How far (pixels) a disparity may be from its window's mean to be averaged with it.
SMOOTH_GATE_PX = 0.5


class StereoMatcher:
    """Disparity by OpenCV on the CPU, with its left-right check and speckle filter, as depth."""

    def __init__(
        self, settings: Stereo, fx_px: float, baseline_m: float, range_m: tuple[float, float]
    ) -> None:
        s = settings
        m: cv2.StereoMatcher
        n = int(math.ceil(s.num_disparities / 16) * 16)
        block = s.block_size | 1
        if s.matcher == "bm":
            m = cv2.StereoBM.create(numDisparities=n, blockSize=max(block, 5))
            m.setUniquenessRatio(s.uniqueness_ratio)
            m.setTextureThreshold(10)
            m.setPreFilterCap(31)
        elif s.matcher == "sgbm":
            m = cv2.StereoSGBM.create(
                minDisparity=0,
                numDisparities=n,
                blockSize=block,
                P1=8 * block * block,
                P2=32 * block * block,
                disp12MaxDiff=s.lr_max_diff,
                preFilterCap=63,
                uniquenessRatio=s.uniqueness_ratio,
                mode=SGBM_PATHS[s.sgbm_paths],
            )
        else:
            raise CalibrationError(f"stereo matcher '{s.matcher}': expected sgbm or bm")
        self.row_step = s.row_step
        # a blob's area in matched pixels: row_step rows of the image make one
        m.setSpeckleWindowSize(s.speckle_window // s.row_step)
        m.setSpeckleRange(s.speckle_range)
        m.setDisp12MaxDiff(s.lr_max_diff)
        self.matcher = m
        tall = (s.smooth_px * 2) // s.row_step
        self.smooth = (s.smooth_px | 1, tall | 1) if s.smooth_px > 1 else None
        three_way = s.matcher == "sgbm" and s.sgbm_paths == "3way"
        self.pull_rows = s.pull_rows if three_way else 0.0
        self.num_disparities = n
        # the columns, and the rows at the top and bottom, whose matching window hangs over the
        # edge; with row_step rows matched as one, the matched rows that cover at least as many
        # image rows (rounded up), not the window's own reach, which grows with row_step (the
        # stereo bench's nearest range bin, where the bottom rows fall, keeps its error)
        self.margin = block // 2 + 1
        self.margin_rows = -(-self.margin // s.row_step)
        self.fb = float(fx_px * baseline_m)
        self.range_m = range_m

    def disparity(self, left_grey: np.ndarray, right_grey: np.ndarray) -> np.ndarray:
        """float32 HxW disparity in pixels of the rectified left image, NaN where unmatched.

        The images are matched as given (`Rectifier.grey_pair` makes them, blurred), each
        `row_step` rows averaged into one first; the matched rows' disparities are then
        interpolated back to every row (`_every_row`)."""
        h, w = left_grey.shape[:2]
        if self.row_step > 1:
            size = (w, max(1, round(h / self.row_step)))
            left_grey, right_grey = (
                cv2.resize(g, size, interpolation=cv2.INTER_AREA) for g in (left_grey, right_grey)
            )
        raw = self.matcher.compute(left_grey, right_grey)
        disp = raw.astype(np.float32) * np.float32(1 / 16)
        valid = raw > 0
        # the matching window hangs over the image's edge there: those disparities are guesses
        m, r = self.margin, self.margin_rows
        valid[:r] = valid[-r:] = False
        valid[:, -m:] = False
        if self.smooth is not None:
            disp = self._smooth(disp, valid)
        if self.pull_rows:
            disp = self._unpull(disp, valid)
        if self.row_step > 1:
            return self._every_row(disp, valid, h)
        disp[~valid] = np.nan
        return disp

    @staticmethod
    def _every_row(disp: np.ndarray, valid: np.ndarray, height: int) -> np.ndarray:
        """The matched rows' disparities at every one of `height` rows, NaN where unmatched.

        Linear between matched rows, each of which stands for the rows it averaged (their
        middle), so a slanted ground keeps its gradient; a row between a valid and an unmatched
        one is valid only where mostly valid rows made it (weights of 3/4 or more)."""
        size = (disp.shape[1], height)
        w = valid.astype(np.float32)
        num = cv2.resize(np.where(valid, disp, np.float32(0)), size, interpolation=cv2.INTER_LINEAR)
        den = cv2.resize(w, size, interpolation=cv2.INTER_LINEAR)
        out = cv2.divide(num, cv2.max(den, 1e-6))
        out[den < 0.75] = np.nan
        return out

    def _unpull(self, disp: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Undo the pull of 3way's one vertical path, which runs down the image only.

        Its costs reach each pixel from the rows above, so on a surface whose disparity changes
        down the image (the ground: it grows by baseline / camera height per row) each estimate
        lands where the rows `pull_rows` above would be (matched rows), short by that many rows
        times the vertical gradient; depth comes out long. The gradient is taken over a window
        9 px wide and about 9 image rows tall and used only where it is gentle (below 0.2 px per
        image row), which keeps depth edges as they are.
        """
        x = np.where(valid, disp, np.float32(0))
        r = self.row_step  # a matched row is r rows of the image: gradients per row grow by r
        gy = cv2.blur(cv2.Sobel(x, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8), (9, (9 // r) | 1))
        use = valid & (np.abs(gy) < 0.2 * r)
        np.copyto(disp, disp + np.float32(self.pull_rows) * gy, where=use)
        return disp

    def _smooth(self, disp: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Average each valid disparity with the ones in its window that agree with it.

        Semi-global matching's sub-pixel estimates lock towards whole pixels, which turns a
        slanted plane (the ground: disparity affine in the pixel position) into terraces whose
        edges look like small steps. A symmetric average keeps an affine function as it is and
        spreads the terraces out. Two passes keep depth edges: the first averages every valid
        disparity of the window; the second only those within `SMOOTH_GATE_PX` of that first
        mean, so the far side of an edge a pixel or more deep (the wall behind a car)
        drops out of it, and a pixel takes the second mean only when it agrees with it as well.
        """
        k = self.smooth
        assert k is not None
        gate = np.float32(SMOOTH_GATE_PX)
        w = valid.astype(np.float32)
        num = cv2.boxFilter(cv2.multiply(disp, w), -1, k, borderType=cv2.BORDER_CONSTANT)
        den = cv2.boxFilter(w, -1, k, borderType=cv2.BORDER_CONSTANT)  # share of valid pixels
        mean = cv2.divide(num, cv2.max(den, 1e-6))
        w2 = (valid & (cv2.absdiff(mean, disp) < gate)).astype(np.float32)
        num = cv2.boxFilter(cv2.multiply(disp, w2), -1, k, borderType=cv2.BORDER_CONSTANT)
        den2 = cv2.boxFilter(w2, -1, k, borderType=cv2.BORDER_CONSTANT)
        mean = cv2.divide(num, cv2.max(den2, 1e-6))
        keep = (den >= 0.5) & (den2 > 0) & (cv2.absdiff(mean, disp) < gate)
        np.copyto(disp, mean, where=keep & valid)
        return disp

    def depth(self, left_grey: np.ndarray, right_grey: np.ndarray) -> np.ndarray:
        """float32 HxW metres aligned to the rectified left image, NaN where invalid."""
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.float32(self.fb) / self.disparity(left_grey, right_grey)
        lo, hi = self.range_m
        z[~((z >= lo) & (z <= hi))] = np.nan
        return z


@dataclass(frozen=True)
class CalibrationResult:
    """What `calibrate_pairs` found: the calibration and how well it fits its images."""

    calibration: StereoCalibration
    rms_px: float
    pairs_used: int
    pairs_rejected: list[str]


def split_pair(image: np.ndarray, source: str) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) halves of a side-by-side image."""
    h, w = image.shape[:2]
    if w % 2:
        raise CalibrationError(f"{source}: {w}x{h} has an odd width; not a side-by-side pair")
    return image[:, : w // 2], image[:, w // 2 :]


def calibrate_pairs(
    pairs: list[tuple[str, np.ndarray, np.ndarray]],
    board: tuple[int, int],
    square_m: float,
    min_pairs: int = 6,
) -> CalibrationResult:
    """Calibrate a stereo pair from checkerboard views.

    pairs: (name, left, right) uint8 images of one eye's size each; board: inner corners
    (columns, rows); square_m: side of one square. Views where either eye misses the board
    are skipped and named in the result; fewer than `min_pairs` usable views is an error.
    """
    cols, rows = board
    grid = np.zeros((cols * rows, 3), np.float32)
    grid[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_m
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    obj, pts_l, pts_r, rejected = [], [], [], []
    size: tuple[int, int] | None = None
    for name, left, right in pairs:
        grey = [
            cv2.cvtColor(im, cv2.COLOR_BGR2GRAY) if im.ndim == 3 else im for im in (left, right)
        ]
        shape = (grey[0].shape[1], grey[0].shape[0])
        if size is None:
            size = shape
        if shape != size or grey[1].shape != grey[0].shape:
            raise CalibrationError(f"{name}: {shape[0]}x{shape[1]} per eye, the others {size}")
        found = []
        for g in grey:
            ok, corners = cv2.findChessboardCorners(
                g, board, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
            )
            if not ok:
                break
            found.append(cv2.cornerSubPix(g, corners, (5, 5), (-1, -1), criteria))
        if len(found) < 2:
            rejected.append(name)
            continue
        obj.append(grid)
        pts_l.append(found[0])
        pts_r.append(found[1])
    if size is None or len(obj) < min_pairs:
        raise CalibrationError(
            f"the board ({cols}x{rows} inner corners) was found in both eyes of {len(obj)} of "
            f"{len(pairs)} views; at least {min_pairs} are needed (check --board, light, focus)"
        )
    _, K1, D1, _, _ = cv2.calibrateCamera(obj, pts_l, size, None, None)
    _, K2, D2, _, _ = cv2.calibrateCamera(obj, pts_r, size, None, None)
    rms, K1, D1, K2, D2, R, T, _, _ = cv2.stereoCalibrate(
        obj,
        pts_l,
        pts_r,
        K1,
        D1,
        K2,
        D2,
        size,
        flags=cv2.CALIB_USE_INTRINSIC_GUESS,
        criteria=criteria,
    )
    calib = StereoCalibration(
        size, K1, D1.ravel(), K2, D2.ravel(), R, T.ravel(), source="assist calibrate"
    )
    return CalibrationResult(calib, float(rms), len(obj), rejected)


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def load_pairs(sources: list[Path], every: int = 10) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Side-by-side views from image files, folders of them, or videos (every `every`-th frame)."""
    pairs: list[tuple[str, np.ndarray, np.ndarray]] = []
    for src in sources:
        if src.is_dir():
            files = sorted(p for p in src.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not files:
                raise CalibrationError(f"{src}: no images ({', '.join(IMAGE_SUFFIXES)})")
        elif src.is_file():
            files = [src]
        else:
            raise CalibrationError(f"{src}: no such file or folder")
        for f in files:
            if f.suffix.lower() in IMAGE_SUFFIXES:
                image = cv2.imread(str(f), cv2.IMREAD_COLOR)
                if image is None:
                    raise CalibrationError(f"{f}: not a readable image")
                pairs.append((str(f), *split_pair(image, str(f))))
                continue
            cap = cv2.VideoCapture(str(f))
            if not cap.isOpened():
                raise CalibrationError(f"{f}: neither an image nor a video OpenCV can read")
            k = 0
            while True:
                ok, frame = cap.read()
                if not ok:
                    break
                if k % every == 0:
                    pairs.append((f"{f}#{k}", *split_pair(frame, str(f))))
                k += 1
            cap.release()
    return pairs
