format: assist-walk/1
camera:
  profile: zedmini
  model: Stereolabs ZED Mini
  serial: null
intrinsics:
  width: 320
  height: 240
  fx: 167.72322586603588
  fy: 223.33086054369474
  cx: 159.5
  cy: 119.5
depth:
  unit: mm
  aligned_to: color
fps: 15.0
frames: 105
color_format: jpg
labels: assist
complete: true
provenance:
  tool: assist synth
  created_utc: '2026-12-14T01:28:59+00:00'
  source: synthetic
  seed: 25
  ideal_depth: false
  steady: false
