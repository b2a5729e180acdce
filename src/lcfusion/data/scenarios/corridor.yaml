# A 2 m wide, 12 m long corridor: boxes against alternate walls force a slalom, and a box
# printed with scikit-image's chelsea photo (EfficientNet-Lite0: "Egyptian cat") stands near
# the end. Units: metres and degrees; world frame X along the corridor. See docs/simulator.md.
name: corridor
description: Narrow corridor with boxes on alternate sides and a cat picture near the end.
seed: 11
room:
  x_min_m: -0.6
  x_max_m: 11.5
  y_min_m: -1.0
  y_max_m: 1.0
  wall_height_m: 1.0
obstacles:
  - name: carton_left
    position_m: [3.0, 0.7]
    geometry: {shape: box, size_m: [0.5, 0.6, 0.5]}
  - name: carton_right
    position_m: [5.5, -0.7]
    geometry: {shape: box, size_m: [0.5, 0.6, 0.5]}
  - name: bin
    position_m: [7.5, 0.75]
    geometry: {shape: cylinder, radius_m: 0.2, height_m: 0.6}
    color: [0.2, 0.45, 0.25]
objects:
  - name: cat_box
    label: Egyptian cat
    position_m: [9.3, -0.55]
    geometry: {shape: box, size_m: [0.6, 0.6, 0.4]}
    texture: {skimage: chelsea}
robot:
  start: {x_m: 0.0, y_m: 0.0, theta_deg: 0.0}
mission:
  goal: {x_m: 10.8, y_m: 0.2, theta_deg: 0.0}
  dwell_s: 5.0
  time_limit_s: 120.0
