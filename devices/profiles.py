"""Camera profiles: optics, depth sensor model, mounting and imaging traits of each camera.

Read from `config/cameras/NAME.yaml`. The synthetic world renders through a profile; live
backends take their stream resolution and fps from it. Values for the four cameras of the
ERF-PSPNet paper come from its Table 1; the rest is documented per file.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from config import CONFIG_DIR
from devices.frame import Intrinsics
from devices.schema import load_yaml, shipped_path, spec


@dataclass(frozen=True, kw_only=True)
class DepthModel:
    # Stereo baseline.
    baseline_m: float = spec(range=(0.01, 1.0), unit="m")
    # Closest valid depth.
    min_m: float = spec(range=(0.05, 5.0), unit="m")
    # Farthest valid depth.
    max_m: float = spec(range=(1.0, 100.0), unit="m")
    # Std of the disparity error; depth error grows as z^2 / (f * B) times this.
    disparity_noise_px: float = spec(default=0.08, range=(0.0, 2.0), unit="px")
    # Disparity quantisation step of the matcher (subpixel resolution).
    disparity_step_px: float = spec(default=0.125, range=(0.0, 1.0), unit="px")
    # Fraction of pixels lost to random blob-shaped holes.
    hole_fraction: float = spec(default=0.02, range=(0.0, 0.8))
    # Depth beyond which the map thins out (density falls linearly to max_m).
    sparse_from_m: float = spec(default=8.0, range=(0.5, 100.0), unit="m")
    # Local intensity std below which stereo matching fails (0 = never).
    texture_threshold: float = spec(default=0.0, range=(0.0, 0.2))


@dataclass(frozen=True, kw_only=True)
class Mount:
    # Height of the optical centre above the ground the wearer stands on.
    height_m: float = spec(range=(0.3, 2.5), unit="m")
    # Downward pitch of the optical axis (positive looks down).
    pitch_deg: float = spec(range=(-30.0, 60.0), unit="deg")
    # Where it is worn: head (more sway and scanning) or chest (steadier).
    worn_on: str = spec(default="head", choices=("head", "chest", "hand"))


@dataclass(frozen=True, kw_only=True)
class Imaging:
    # Exposure time; with angular speed it sets motion-blur length.
    exposure_ms: float = spec(default=8.0, range=(0.1, 100.0), unit="ms")
    # Rolling-shutter readout time top to bottom (0 = global shutter).
    readout_ms: float = spec(default=0.0, range=(0.0, 60.0), unit="ms")
    # Per-channel gains applied after exposure (a bluish cast has blue > 1).
    color_gain: tuple[float, float, float] = spec(default=(1.0, 1.0, 1.0), range=(0.3, 2.0))
    # Strength of veiling glare and flare from bright light.
    stray_light: float = spec(default=0.05, range=(0.0, 1.0))
    # Exposure bias relative to auto exposure.
    exposure_ev: float = spec(default=0.0, range=(-3.0, 3.0), unit="EV")
    # Chance per walk segment of a strong overexposure episode.
    overexposure_chance: float = spec(default=0.1, range=(0.0, 1.0))
    # Std of sensor read noise on a 0-1 scale.
    noise: float = spec(default=0.01, range=(0.0, 0.2))
    # Defocus / lens softness as a Gaussian sigma at the native resolution.
    blur_px: float = spec(default=0.4, range=(0.0, 5.0), unit="px")
    # Corner darkening (0 = none, 1 = black corners).
    vignetting: float = spec(default=0.2, range=(0.0, 1.0))
    # Colour saturation factor of the camera's processing.
    saturation: float = spec(default=1.0, range=(0.2, 2.0))


@dataclass(frozen=True, kw_only=True)
class Stereo:
    """How the side-by-side stereo backends match the pair on the CPU (devices/stereo.py)."""

    # sgbm: semi-global matching (dense, default); bm: block matching (faster, sparser).
    matcher: str = spec(default="sgbm", choices=("sgbm", "bm"))
    # Semi-global matching's cost paths (OpenCV's modes): 3way, the fastest, whose vertical
    # paths only run down the image and so pull the slanted ground's disparities towards the
    # farther rows above (its depth comes out 1-1.5 % long at 2-5 m); hh4, four paths (left,
    # right, down and up) without that pull, at 1.4-1.7x the time; hh, all eight paths
    # (`assist bench --suite stereo` measures the profile's choice and hh4).
    sgbm_paths: str = spec(default="3way", choices=("3way", "hh4", "hh"))
    # Width the rectified pair is matched and delivered at (the height keeps the aspect).
    width: int = spec(default=448, range=(64, 4096), unit="px")
    # Disparity search range at that width (rounded up to a multiple of 16); sets the nearest depth.
    num_disparities: int = spec(default=48, range=(16, 256), unit="px")
    # Matching window side (odd).
    block_size: int = spec(default=7, range=(3, 21), unit="px")
    # How much better the best match must be than the second best.
    uniqueness_ratio: int = spec(default=10, range=(0, 50), unit="%")
    # Left-right consistency: largest allowed difference of the two disparities (-1: off).
    lr_max_diff: int = spec(default=1, range=(-1, 16), unit="px")
    # Speckle filter: blobs smaller than this are removed (0: off).
    speckle_window: int = spec(default=100, range=(0, 1000), unit="px")
    # Speckle filter: largest disparity step inside one blob.
    speckle_range: int = spec(default=2, range=(1, 16), unit="px")
    # Width of the window (twice as tall) that averages agreeing disparities, undoing the
    # matcher's sub-pixel terraces on the ground (1: off).
    smooth_px: int = spec(default=7, range=(1, 31), unit="px")
    # The 3way paths' pull towards the rows above, undone: each disparity gains this many rows
    # times its smoothed vertical gradient (`assist bench --suite stereo`; 0: off). hh4 and hh
    # have no pull and take no correction.
    pull_rows: float = spec(default=1.5, range=(0.0, 5.0), unit="px")
    # Rows matched as one, for a slower CPU: the rectified grey pair is averaged over this many
    # rows before matching, and the disparities are brought back to every row. Disparity runs
    # along the rows, so depth keeps most of its precision, and matching takes about half the
    # time at 2, with a little more error at range (`assist bench --suite stereo` measures 2
    # beside the profile's choice; docs/cameras.md). The window, the speckle filter's area, the
    # smoothing's height and the pull correction count matched rows (1: every row matched).
    row_step: int = spec(default=1, range=(1, 4))
    # Gaussian blur of both eyes before matching, in pixels at the matching width, against
    # sensor noise and, applied before the eyes are shrunk to that width, aliasing (0: off).
    blur_px: float = spec(default=0.8, range=(0.0, 3.0), unit="px")
    # Disparity error of the matcher as the planner assumes it: it raises its step threshold
    # with range by it, so noisy far ground is no drop-off. Its errors have a long tail
    # (featureless patches, objects' edges), so this is the standard deviation that their 95th
    # percentile implies (`assist bench --suite stereo` measures it as sd(p95), beside the
    # robust sd of the core, about half as large).
    disparity_noise_px: float = spec(default=0.2, range=(0.0, 2.0), unit="px")


@dataclass(frozen=True, kw_only=True)
class CameraProfile:
    # Profile name used on the command line.
    name: str = spec()
    # Device model, e.g. "Intel RealSense D435".
    model: str = spec()
    description: str = spec(default="")
    # Stream resolution.
    width: int = spec(range=(16, 4096), unit="px")
    height: int = spec(range=(16, 4096), unit="px")
    # Stream rate.
    fps: float = spec(range=(1.0, 120.0), unit="Hz")
    # Field of view of the colour image (depth is aligned to it).
    hfov_deg: float = spec(range=(10.0, 170.0), unit="deg")
    vfov_deg: float = spec(range=(10.0, 170.0), unit="deg")
    depth: DepthModel = spec()
    mount: Mount = spec()
    imaging: Imaging = spec(default=Imaging())
    # Side-by-side stereo matching (the ZED as a UVC camera, generic USB stereo cameras).
    stereo: Stereo = spec(default=Stereo())
    # Where the numbers come from.
    source: str = spec(default="")

    def intrinsics(self, width: int | None = None, height: int | None = None) -> Intrinsics:
        """Intrinsics at the stream resolution, or scaled to width x height."""
        native = Intrinsics.from_fov(self.width, self.height, self.hfov_deg, self.vfov_deg)
        if width is None and height is None:
            return native
        return native.scaled(width or self.width, height or self.height)


def profile_names() -> list[str]:
    return sorted(p.stem for p in (CONFIG_DIR / "cameras").glob("*.yaml"))


@lru_cache(maxsize=32)
def load_profile(name_or_path: str) -> CameraProfile:
    """A shipped profile by name (config/cameras/NAME.yaml) or a YAML path."""
    return load_yaml(
        shipped_path(name_or_path, CONFIG_DIR / "cameras", "camera profile"), CameraProfile
    )
