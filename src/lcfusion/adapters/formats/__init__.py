"""Readers and writers for lcfusion's file formats.

camera_info YAML, extrinsic YAML, scan JSON, PCD, CARMEN logs, images and the calibration
file sets (correspondence tables, board-pair folders).

Who imports it: the app layer, other adapters that read or write these files (the JSONL
sink's schema is also the ROS sink's), benchmarks, examples and tests; it imports only
``lcfusion.core``, never ``lcfusion.app``.
"""
