"""Targets, objective and calibration of the model against reported results."""

from bmh.calibration.calibrate import CalibrationResult, calibrate
from bmh.calibration.targets import Target, TargetSet, load_targets, score

__all__ = ["CalibrationResult", "Target", "TargetSet", "calibrate", "load_targets", "score"]
