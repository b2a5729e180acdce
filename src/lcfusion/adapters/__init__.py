"""Adapters to the outside world, one package each.

``formats`` (files, the JSON record schema, JSONL sinks), ``classifiers`` (torch, ONNX
Runtime, OpenVINO), ``numba_localise`` (the compiled localiser), ``ros`` (live ROS 1 and the
one message layer), ``rosbag`` (bags through rosbags), ``sim`` (every simulator and scene
generator), ``render`` (every picture and video).

Who may import them: ``lcfusion.app`` (its composition root builds them) and one another;
they import ``lcfusion.core`` but never ``lcfusion.app``. Heavy optional dependencies (torch,
onnxruntime, openvino, rospy, mujoco, numba, matplotlib) are imported only inside the adapter
that needs them, so importing this package stays light.
"""
