"""The pure core of lcfusion: maths, value types and the ports; no I/O, no heavy frameworks.

What lives here: the value types (``types``), what flows through a run (``frames``), the ports
(``ports``: Classifier, Localiser, FrameDetector, SensorSource, RobotBase, Clock,
DetectionSink), and the stages as plain functions (geometry, clustering, proposals,
preprocessing, voting, sync, tf_tree, world_map, calibration/, navigation/).

Who may import it: everyone. It imports only numpy, scipy, scikit-learn, OpenCV, pydantic and
:mod:`lcfusion.errors` — never ``lcfusion.adapters`` or ``lcfusion.app``
(``tests/test_architecture.py`` checks).
"""
