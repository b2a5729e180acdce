# lcfusion's defaults, but every cluster in view is recognised (not only the closest one).
# Used as a third preset:  lcfusion eval sim --config examples/configs/all_objects.yaml
pipeline:
  selection: all
