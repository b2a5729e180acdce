"""Adapters to the outside world: file formats, classifiers, ROS bags, live ROS, the simulator.

Heavy optional dependencies (torch, onnxruntime, rospy, mujoco) are imported only inside the
adapter module that needs them, so importing this package stays light.
"""
