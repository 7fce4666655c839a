# Camera profile: KR-Vision smart glasses (Intel RealSense R200)
# Source: ERF-PSPNet paper Table 1 (FOV, resolution, depth range 0.35 m to ~10 m, baseline 70 mm); imaging traits from its Sec. 3B/4E and Fig. 7.
name: glasses
model: "KR-Vision smart glasses (Intel RealSense R200)"
description: "Head-worn glasses with an R200 active-stereo module: narrow FOV, sparse noisy depth, rolling-shutter colour with a bluish cast."
# Stream resolution, pixels.
width: 640
height: 480
# Stream rate, Hz.
fps: 30
# Field of view of the colour image, degrees (depth is aligned to colour).
hfov_deg: 55.1
vfov_deg: 42.7
depth:
  # Stereo baseline, metres.
  baseline_m: 0.07
  # Valid depth range, metres.
  min_m: 0.35
  max_m: 10.0
  # Std of disparity error, pixels at the stream resolution (depth error ~ z^2 / (f * B) * this).
  disparity_noise_px: 0.14
  # Subpixel disparity step of the matcher, pixels.
  disparity_step_px: 0.125
  # Fraction of pixels lost to blob-shaped holes.
  hole_fraction: 0.12
  # Depth beyond which the map thins out linearly to max_m, metres.
  sparse_from_m: 4.0
  # Local intensity std (0-1) below which matching fails (sky, blank walls, glare).
  texture_threshold: 0.008
mount:
  # Optical centre above the ground, metres.
  height_m: 1.62
  # Downward pitch of the optical axis, degrees.
  pitch_deg: 14
  # head, chest or hand (sets walking sway and head scanning).
  worn_on: head
imaging:
  # Exposure time, milliseconds (with rotation speed: motion-blur length).
  exposure_ms: 12
  # Rolling-shutter readout top to bottom, milliseconds (0 = global shutter).
  readout_ms: 28
  # Per-channel gains, RGB (blue > 1 is a bluish cast).
  color_gain: [0.9, 0.98, 1.14]
  # Veiling glare and flare strength, 0-1.
  stray_light: 0.25
  # Exposure bias relative to auto exposure, EV.
  exposure_ev: 0.0
  # Chance per walk segment of a strong overexposure episode, 0-1.
  overexposure_chance: 0.25
  # Sensor noise std on a 0-1 scale.
  noise: 0.02
  # Lens softness, Gaussian sigma in pixels at the stream resolution.
  blur_px: 0.8
  # Corner darkening, 0-1.
  vignetting: 0.35
  # Colour saturation factor of the camera's processing.
  saturation: 0.85
source: "ERF-PSPNet paper Table 1 (FOV, resolution, depth range 0.35 m to ~10 m, baseline 70 mm); imaging traits from its Sec. 3B/4E and Fig. 7."
