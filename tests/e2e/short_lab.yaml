# A shortened thesis lab run for the end-to-end test: one carton, the espresso box beside the
# path, a 3 s dwell, a 4 m drive.
name: short_lab
description: Shortened lab run for CI - one carton, one espresso box, 3 s dwell.
seed: 3
room: {x_min_m: -1.0, x_max_m: 5.0, y_min_m: -2.0, y_max_m: 2.5}
obstacles:
  - {name: carton, position_m: [1.6, 1.3], geometry: {shape: box, size_m: [0.5, 0.5, 0.5]}}
objects:
  - name: espresso_box
    label: espresso
    position_m: [2.0, -0.3]
    yaw_deg: 0
    geometry: {shape: box, size_m: [0.6, 0.6, 0.4]}
    texture: {skimage: coffee}
camera: {width_px: 480, height_px: 360}
mission:
  goal: {x_m: 3.8, y_m: 1.0, theta_deg: 0.0}
  dwell_s: 3.0
  time_limit_s: 40.0
