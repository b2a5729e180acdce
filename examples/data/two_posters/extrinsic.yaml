# X_cam = R * X_laser + t; camera optical frame (z fwd, x right, y down)
convention: optical
translation: [0.0, 0.2, 0.0]
rotation: [0.5, -0.5, 0.5, 0.5]
source_frame: laser
target_frame: camera
