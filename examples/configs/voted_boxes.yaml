# lcfusion's defaults with the voted box reported (the thesis' way, and lcfusion's default
# before refined boxes): each detection reports the one of its three default boxes whose
# crop won the vote, instead of the box fitted to the object.
#   lcfusion eval sim --config examples/configs/voted_boxes.yaml
pipeline:
  proposals: {mode: thesis}
