# lcfusion's defaults with refined boxes: every detection reports one box fitted to the
# object (the laser gives its sides and bottom, the image its top); the label still comes
# from the vote over the three default boxes.
#   lcfusion eval sim --config examples/configs/refined_boxes.yaml
pipeline:
  proposals: {mode: refined}
