# Camera profile: Stereolabs ZED Mini
# Source: ERF-PSPNet paper Table 1 (FOV 87.3x56.5 deg, 640x360, 0.2 to 12 m, baseline 63 mm).
name: zedmini
model: "Stereolabs ZED Mini"
description: "Hand-held at head height: widest FOV of the four, passive stereo, rolling shutter, noticeable stray light."
# Stream resolution, pixels.
width: 640
height: 360
# Stream rate, Hz.
fps: 15
# Field of view of the colour image, degrees (depth is aligned to colour).
hfov_deg: 87.3
vfov_deg: 56.5
depth:
  # Stereo baseline, metres.
  baseline_m: 0.063
  # Valid depth range, metres.
  min_m: 0.2
  max_m: 12.0
  # Std of disparity error, pixels at the stream resolution (depth error ~ z^2 / (f * B) * this).
  disparity_noise_px: 0.1
  # Subpixel disparity step of the matcher, pixels.
  disparity_step_px: 0.0625
  # Fraction of pixels lost to blob-shaped holes.
  hole_fraction: 0.03
  # Depth beyond which the map thins out linearly to max_m, metres.
  sparse_from_m: 8.0
  # Local intensity std (0-1) below which matching fails (sky, blank walls, glare).
  texture_threshold: 0.006
mount:
  # Optical centre above the ground, metres.
  height_m: 1.55
  # Downward pitch of the optical axis, degrees.
  pitch_deg: 12
  # head, chest or hand (sets walking sway and head scanning).
  worn_on: hand
imaging:
  # Exposure time, milliseconds (with rotation speed: motion-blur length).
  exposure_ms: 7
  # Rolling-shutter readout top to bottom, milliseconds (0 = global shutter).
  readout_ms: 14
  # Per-channel gains, RGB (blue > 1 is a bluish cast).
  color_gain: [1.0, 1.0, 1.0]
  # Veiling glare and flare strength, 0-1.
  stray_light: 0.12
  # Exposure bias relative to auto exposure, EV.
  exposure_ev: 0.0
  # Chance per walk segment of a strong overexposure episode, 0-1.
  overexposure_chance: 0.1
  # Sensor noise std on a 0-1 scale.
  noise: 0.012
  # Lens softness, Gaussian sigma in pixels at the stream resolution.
  blur_px: 0.4
  # Corner darkening, 0-1.
  vignetting: 0.2
  # Colour saturation factor of the camera's processing.
  saturation: 1.0
source: "ERF-PSPNet paper Table 1 (FOV 87.3x56.5 deg, 640x360, 0.2 to 12 m, baseline 63 mm)."
# How the CPU backend (zedmini-uvc) matches the pair: a wider smoothing window than the default
# (7) suits this camera's short baseline at range (`assist bench --suite stereo`; the figures
# with both windows are in docs/cameras.md). On prgbd it gave more false warnings, so it is
# this profile's alone. A 9 px matching window (default 7) lowered the 4-5 m error of the
# stereo bench on each of three rendered walks (seeds 21, 22, 33) by 0.02-0.04 points.
stereo:
  smooth_px: 15
  block_size: 9
