"""The application layer: settings, the composition root, the services and the CLI.

``config`` (pydantic settings), ``bootstrap`` (the one place that builds adapters: sources,
sinks, classifiers, localisers, pipelines, robot bases, clocks), the services that receive
them (``pipeline``, ``mission``, ``bag_run``, ``demo/``, ``barn``, ``navigate2d``,
``ros_node``, ``detect_files``, ``calibration``, ``localisation``) and ``cli/``.

Who may import it: users' scripts, ``bench/``, ``examples/``, the tests and :mod:`lcfusion`'s
public API; never ``lcfusion.core`` or ``lcfusion.adapters``. Services other than
``bootstrap`` do not construct adapters (``tests/test_architecture.py`` checks).
"""
