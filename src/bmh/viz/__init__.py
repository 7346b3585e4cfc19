"""Drawing a run: response figures, the occupant at successive instants, animation, viewer.

=====================  ==================================================================
module                 content
=====================  ==================================================================
:mod:`.figures`        the paper-style response figures (:func:`write_plots`)
:mod:`.geometry`       drawing geometry of a model and environment (model side)
:mod:`.scene`          the drawable scene of a responses dataset (dataset side)
:mod:`.stick`          the occupant drawn at one instant; :func:`write_motion_strip`
:mod:`.animation`      :func:`write_animation` (GIF)
:mod:`.viewer`         :func:`write_viewer`: one self-contained HTML page with a time slider
=====================  ==================================================================

Everything here depends only on the responses dataset (``docs/conventions.md``) or, for
:mod:`.geometry`, on the model and environment specs; it never imports the dynamics core.
Matplotlib is imported only when a drawing function is called.
"""

from bmh.viz._common import SIGN_NOTE
from bmh.viz.animation import write_animation
from bmh.viz.figures import required_plot_channels, write_plots
from bmh.viz.stick import write_motion_strip
from bmh.viz.viewer import write_viewer

__all__ = [
    "SIGN_NOTE",
    "required_plot_channels",
    "write_animation",
    "write_motion_strip",
    "write_plots",
    "write_viewer",
]
