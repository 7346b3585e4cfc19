"""Validation of the model: targets, the high-severity check, parameter provenance and a
sensitivity screening, written as one report folder (``bmh validate``).

Modules: :mod:`~bmh.validation.checks` (end-stop excursions, parameter listing),
:mod:`~bmh.validation.render` (report.md, the Morris design CSV) and
:mod:`~bmh.validation.report` (:func:`validate`: runs, scoring, the verdict, the folder)."""

from bmh.validation.report import DEFAULT_END_STOP_MARGIN_DEG, ValidationReport, end_stop_excursions, validate

__all__ = ["DEFAULT_END_STOP_MARGIN_DEG", "ValidationReport", "end_stop_excursions", "validate"]
