"""Many-run work (calibration, sensitivity, design studies): one executor interface."""

from bmh.study.executor import make_executor

__all__ = ["make_executor"]
