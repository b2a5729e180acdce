# An object ImageNet has no class for: a box printed with ArUco marker 7 (DICT_4X4_50) on
# cardboard (aruco_box.png, lcfusion.adapters.sim.marker_texture.marker_face(7, 256)).
# The built-in classifier drives past it; teach it the box (docs/new-objects.md,
# "Walk-through") and the robot stops there. One carton on the way for contrast.
# Units: metres and degrees; world frame X east, Y north, Z up. See docs/simulator.md.
name: aruco_box
description: A box marked with a printed ArUco pattern beside the path - teach it with lcfusion finetune.
seed: 11
room: {x_min_m: -1.0, x_max_m: 5.5, y_min_m: -2.0, y_max_m: 2.5}
obstacles:
  - {name: carton, position_m: [1.6, 1.3], geometry: {shape: box, size_m: [0.5, 0.5, 0.5]}}
objects:
  - name: aruco_box
    label: aruco-box
    position_m: [2.0, -0.3]
    yaw_deg: 0
    geometry: {shape: box, size_m: [0.6, 0.6, 0.4]}
    texture: {file: aruco_box.png}
robot:
  start: {x_m: 0.0, y_m: 0.0, theta_deg: 0.0}
camera: {width_px: 480, height_px: 360}
mission:
  goal: {x_m: 3.8, y_m: 1.0, theta_deg: 0.0}
  dwell_s: 3.0
  time_limit_s: 40.0
