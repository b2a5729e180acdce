# lcfusion live-node settings for a Pioneer 3-DX with RosAria, a SICK LMS200 and a USB camera.
# Layout: lcfusion.app.config.RosNodeConfig (docs/ros.md). Every key is optional.
ros:
  topics:
    scan: /scan
    image: /camera/image_raw          # end it in /compressed for sensor_msgs/CompressedImage
    camera_info: /camera/camera_info
    odom: /RosAria/pose
    cmd_vel: /RosAria/cmd_vel
  slop_s: 0.05                        # scan/image pairing tolerance (core sync), seconds
  image_offset_s: 0.0
  laser_frame: laser                  # TF frames of the extrinsic lookup
  camera_frame: camera_optical
  extrinsic_yaml: ""                  # or a path: the laser->camera extrinsic YAML instead of TF
  frame_timeout_s: 0.1
  command_timeout_s: 0.5
detector:
  model: {name: efficientnet_lite0, device: auto}
  pipeline:
    selection: closest
    interest_labels: []
    min_score: 0.0
