# Camera profile: Intel RealSense D435
# Source: ERF-PSPNet paper Table 1 (colour FOV 69.4x42.6 deg, 640x360, 0.25 m to ~10 m, baseline 50 mm).
name: d435
model: "Intel RealSense D435"
description: "Hand-held at head height: active stereo with global shutter, colour FOV narrower than depth, less reliable depth at close range."
# Stream resolution, pixels.
width: 640
height: 360
# Stream rate, Hz.
fps: 15
# Field of view of the colour image, degrees (depth is aligned to colour).
hfov_deg: 69.4
vfov_deg: 42.6
depth:
  # Stereo baseline, metres.
  baseline_m: 0.05
  # Valid depth range, metres.
  min_m: 0.25
  max_m: 10.0
  # Std of disparity error, pixels at the stream resolution (depth error ~ z^2 / (f * B) * this).
  disparity_noise_px: 0.09
  # Subpixel disparity step of the matcher, pixels.
  disparity_step_px: 0.03125
  # Fraction of pixels lost to blob-shaped holes.
  hole_fraction: 0.04
  # Depth beyond which the map thins out linearly to max_m, metres.
  sparse_from_m: 6.0
  # Local intensity std (0-1) below which matching fails (sky, blank walls, glare).
  texture_threshold: 0.004
mount:
  # Optical centre above the ground, metres.
  height_m: 1.55
  # Downward pitch of the optical axis, degrees.
  pitch_deg: 12
  # head, chest or hand (sets walking sway and head scanning).
  worn_on: hand
imaging:
  # Exposure time, milliseconds (with rotation speed: motion-blur length).
  exposure_ms: 5
  # Rolling-shutter readout top to bottom, milliseconds (0 = global shutter).
  readout_ms: 0
  # Per-channel gains, RGB (blue > 1 is a bluish cast).
  color_gain: [1.0, 1.0, 1.0]
  # Veiling glare and flare strength, 0-1.
  stray_light: 0.08
  # Exposure bias relative to auto exposure, EV.
  exposure_ev: 0.0
  # Chance per walk segment of a strong overexposure episode, 0-1.
  overexposure_chance: 0.12
  # Sensor noise std on a 0-1 scale.
  noise: 0.012
  # Lens softness, Gaussian sigma in pixels at the stream resolution.
  blur_px: 0.4
  # Corner darkening, 0-1.
  vignetting: 0.2
  # Colour saturation factor of the camera's processing.
  saturation: 1.0
source: "ERF-PSPNet paper Table 1 (colour FOV 69.4x42.6 deg, 640x360, 0.25 m to ~10 m, baseline 50 mm)."
