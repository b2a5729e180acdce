"""``lcfusion demo`` with a scripted classifier, as a process of its own (the fault tests).

    python tests/e2e/demo_under_test.py [DEMO OPTIONS …]

The classifier calls a crop ``espresso`` when it is clearly redder than blue (the coffee
texture of the shortened lab's box), ``other`` otherwise, so a run needs no model weights
and its stops and records still depend on what the camera sees.
"""

from __future__ import annotations

import sys

import numpy as np
from tests.fakes import FakeClassifier

from lcfusion.app import bootstrap
from lcfusion.app.cli import main as cli_main
from lcfusion.app.config import ModelConfig
from lcfusion.core.ports import Classifier
from lcfusion.core.types import Prediction, UInt8Image


def redder_is_espresso(crop: UInt8Image) -> Prediction:
    """``espresso`` (0.9) for a crop clearly redder than blue, else ``other`` (0.7)."""
    mean = crop.reshape(-1, 3).mean(axis=0) if crop.size else np.zeros(3)
    if float(mean[0]) > float(mean[2]) + 20.0:
        return Prediction((("espresso", 0.9), ("other", 0.1)))
    return Prediction((("other", 0.7), ("espresso", 0.2)))


def scripted(_model: ModelConfig) -> Classifier:
    """The scripted classifier in place of the configured model."""
    return FakeClassifier(redder_is_espresso, labels=("espresso", "other"))


if __name__ == "__main__":
    bootstrap.build_classifier = scripted  # type: ignore[assignment]
    sys.exit(cli_main(["demo", *sys.argv[1:]]))
