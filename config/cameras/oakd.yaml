# Camera profile: Luxonis OAK-D (RGB CAM_A with stereo pair)
# Source: Not in the paper. Luxonis OAK-D datasheet: 75 mm baseline, IMX378 RGB at 16:9 about 69x42 deg; min depth ~0.35 m with extended disparity; usable to ~15 m.
name: oakd
model: "Luxonis OAK-D (RGB CAM_A with stereo pair)"
description: "Chest-mounted OAK-D: 75 mm stereo baseline, depth aligned to the RGB camera (CAM_A)."
# Stream resolution, pixels.
width: 640
height: 360
# Stream rate, Hz.
fps: 15
# Field of view of the colour image, degrees (depth is aligned to colour).
hfov_deg: 69.0
vfov_deg: 42.0
depth:
  # Stereo baseline, metres.
  baseline_m: 0.075
  # Valid depth range, metres.
  min_m: 0.35
  max_m: 15.0
  # Std of disparity error, pixels at the stream resolution (depth error ~ z^2 / (f * B) * this).
  disparity_noise_px: 0.1
  # Subpixel disparity step of the matcher, pixels.
  disparity_step_px: 0.125
  # Fraction of pixels lost to blob-shaped holes.
  hole_fraction: 0.03
  # Depth beyond which the map thins out linearly to max_m, metres.
  sparse_from_m: 9.0
  # Local intensity std (0-1) below which matching fails (sky, blank walls, glare).
  texture_threshold: 0.005
mount:
  # Optical centre above the ground, metres.
  height_m: 1.35
  # Downward pitch of the optical axis, degrees.
  pitch_deg: 10
  # head, chest or hand (sets walking sway and head scanning).
  worn_on: chest
imaging:
  # Exposure time, milliseconds (with rotation speed: motion-blur length).
  exposure_ms: 8
  # Rolling-shutter readout top to bottom, milliseconds (0 = global shutter).
  readout_ms: 16
  # Per-channel gains, RGB (blue > 1 is a bluish cast).
  color_gain: [1.0, 1.0, 1.0]
  # Veiling glare and flare strength, 0-1.
  stray_light: 0.08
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
source: "Not in the paper. Luxonis OAK-D datasheet: 75 mm baseline, IMX378 RGB at 16:9 about 69x42 deg; min depth ~0.35 m with extended disparity; usable to ~15 m."
