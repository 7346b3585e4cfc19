"""Plots, stick-figure animation and motion strip of a responses dataset.

Kept for compatibility: the code lives in :mod:`bmh.viz` (figures, stick figure,
animation, viewer); this module re-exports its public functions.
"""

from bmh.viz import (
    SIGN_NOTE,
    required_plot_channels,
    write_animation,
    write_motion_strip,
    write_plots,
    write_viewer,
)

__all__ = [
    "SIGN_NOTE",
    "required_plot_channels",
    "write_animation",
    "write_motion_strip",
    "write_plots",
    "write_viewer",
]
