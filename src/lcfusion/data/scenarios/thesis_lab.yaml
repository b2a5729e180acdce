# The thesis' laboratory proof of concept (Figs. 4.6-4.12), rebuilt for the simulator.
# Start at the origin facing +X, reach (5, 5.2) m with a final heading of 15 degrees, avoid the
# carton boxes on the way (carton_2 stands on the straight line to the goal) and stop in front
# of the object of interest beside the path (a box printed with scikit-image's coffee photo,
# which EfficientNet-Lite0 reads as "espresso").
# Units: metres and degrees; world frame X east, Y north, Z up. See docs/simulator.md.
name: thesis_lab
description: Lab run of the thesis - carton boxes between start and goal, an espresso box on the floor.
seed: 7
room:
  x_min_m: -1.0
  x_max_m: 6.5
  y_min_m: -1.5
  y_max_m: 6.5
  wall_height_m: 1.2
obstacles:
  - name: carton_1
    position_m: [1.0, 2.4]
    geometry: {shape: box, size_m: [0.5, 0.5, 0.55]}
  - name: carton_2
    position_m: [3.4, 3.6]
    yaw_deg: 20
    geometry: {shape: box, size_m: [0.5, 0.6, 0.5]}
  - name: carton_3
    position_m: [4.6, 2.8]
    yaw_deg: -10
    geometry: {shape: box, size_m: [0.6, 0.4, 0.5]}
  - name: bin
    position_m: [2.0, -0.6]
    geometry: {shape: cylinder, radius_m: 0.2, height_m: 0.6}
    color: [0.2, 0.45, 0.25]
objects:
  - name: espresso_box
    label: espresso
    position_m: [2.9, 2.0]
    yaw_deg: 30
    geometry: {shape: box, size_m: [0.6, 0.6, 0.4]}
    texture: {skimage: coffee}
robot:
  start: {x_m: 0.0, y_m: 0.0, theta_deg: 0.0}
laser:
  range_max_m: 8.0
  noise_std_m: 0.005
  rate_hz: 30
camera:
  width_px: 640
  height_px: 480
  fovy_deg: 45
  rate_hz: 10
mission:
  goal: {x_m: 5.0, y_m: 5.2, theta_deg: 15.0, position_tolerance_m: 0.1, yaw_tolerance_deg: 5.0}
  dwell_s: 10.0
  time_limit_s: 150.0
