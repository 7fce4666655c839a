# Camera profile: pRGB-D sensor (Stereolabs ZED based wearable prototype)
# Source: ERF-PSPNet paper Table 1 (FOV 84.9x54.5 deg, 640x360, 0.7 to 20 m, baseline 120 mm); 'less stray light' from Sec. 4E.
name: prgbd
model: "pRGB-D sensor (Stereolabs ZED based wearable prototype)"
description: "Chest-worn ZED-based prototype: wide FOV, long range, passive stereo (fails on texture-less areas), little stray light."
# Stream resolution, pixels.
width: 640
height: 360
# Stream rate, Hz.
fps: 15
# Field of view of the colour image, degrees (depth is aligned to colour).
hfov_deg: 84.9
vfov_deg: 54.5
depth:
  # Stereo baseline, metres.
  baseline_m: 0.12
  # Valid depth range, metres.
  min_m: 0.7
  max_m: 20.0
  # Std of disparity error, pixels at the stream resolution (depth error ~ z^2 / (f * B) * this).
  disparity_noise_px: 0.1
  # Subpixel disparity step of the matcher, pixels.
  disparity_step_px: 0.0625
  # Fraction of pixels lost to blob-shaped holes.
  hole_fraction: 0.03
  # Depth beyond which the map thins out linearly to max_m, metres.
  sparse_from_m: 14.0
  # Local intensity std (0-1) below which matching fails (sky, blank walls, glare).
  texture_threshold: 0.006
mount:
  # Optical centre above the ground, metres.
  height_m: 1.3
  # Downward pitch of the optical axis, degrees.
  pitch_deg: 12
  # head, chest or hand (sets walking sway and head scanning).
  worn_on: chest
imaging:
  # Exposure time, milliseconds (with rotation speed: motion-blur length).
  exposure_ms: 6
  # Rolling-shutter readout top to bottom, milliseconds (0 = global shutter).
  readout_ms: 0
  # Per-channel gains, RGB (blue > 1 is a bluish cast).
  color_gain: [1.0, 1.0, 1.0]
  # Veiling glare and flare strength, 0-1.
  stray_light: 0.02
  # Exposure bias relative to auto exposure, EV.
  exposure_ev: 0.0
  # Chance per walk segment of a strong overexposure episode, 0-1.
  overexposure_chance: 0.05
  # Sensor noise std on a 0-1 scale.
  noise: 0.008
  # Lens softness, Gaussian sigma in pixels at the stream resolution.
  blur_px: 0.3
  # Corner darkening, 0-1.
  vignetting: 0.15
  # Colour saturation factor of the camera's processing.
  saturation: 1.05
source: "ERF-PSPNet paper Table 1 (FOV 84.9x54.5 deg, 640x360, 0.7 to 20 m, baseline 120 mm); 'less stray light' from Sec. 4E."
