"""Readers and writers for lcfusion's file formats.

camera_info YAML, extrinsic YAML, scan JSON, PCD and CARMEN logs.
"""
