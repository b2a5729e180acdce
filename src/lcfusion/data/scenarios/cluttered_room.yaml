# An 8 m x 8 m room cluttered with carton boxes and bins, with two objects of interest on
# the floor: scikit-image's coffee photo ("espresso") and chelsea photo ("Egyptian cat").
# Units: metres and degrees; world frame X east, Y north. See docs/simulator.md.
name: cluttered_room
description: Cluttered room - seven obstacles and two labelled objects between start and goal.
seed: 23
room:
  x_min_m: -1.0
  x_max_m: 7.0
  y_min_m: -1.0
  y_max_m: 7.0
obstacles:
  - {name: carton_a, position_m: [1.5, 0.8], yaw_deg: 15, geometry: {shape: box, size_m: [0.5, 0.5, 0.5]}}
  - {name: carton_b, position_m: [0.8, 3.0], geometry: {shape: box, size_m: [0.6, 0.4, 0.5]}}
  - {name: carton_c, position_m: [3.4, 2.2], yaw_deg: -25, geometry: {shape: box, size_m: [0.5, 0.5, 0.6]}}
  - {name: carton_d, position_m: [4.6, 4.4], yaw_deg: 40, geometry: {shape: box, size_m: [0.5, 0.5, 0.5]}}
  - {name: carton_e, position_m: [2.4, 5.2], geometry: {shape: box, size_m: [0.4, 0.6, 0.5]}}
  - {name: bin_a, position_m: [5.4, 1.6], color: [0.2, 0.45, 0.25], geometry: {shape: cylinder, radius_m: 0.2, height_m: 0.6}}
  - {name: pillar, position_m: [3.0, 3.8], color: [0.6, 0.6, 0.62], geometry: {shape: cylinder, radius_m: 0.15, height_m: 1.2}}
objects:
  - name: espresso_box
    label: espresso
    position_m: [2.3, 1.6]
    yaw_deg: 30
    geometry: {shape: box, size_m: [0.6, 0.6, 0.4]}
    texture: {skimage: coffee}
  - name: cat_box
    label: Egyptian cat
    position_m: [5.7, 4.7]
    yaw_deg: -40
    geometry: {shape: box, size_m: [0.6, 0.6, 0.4]}
    texture: {skimage: chelsea}
robot:
  start: {x_m: 0.0, y_m: 0.0, theta_deg: 30.0}
mission:
  goal: {x_m: 6.0, y_m: 6.0, theta_deg: 90.0}
  dwell_s: 5.0
  time_limit_s: 180.0
