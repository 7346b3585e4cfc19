"""Many-run work (design studies, calibration, sensitivity): one executor interface, one
journal, one fast path.

- :func:`make_executor` -- local processes, this process, or a Dask cluster;
- :func:`run_study` -- a design study (``bmh study``) returning a pandas DataFrame;
- :class:`bmh.study.journal.Journal` -- the JSONL journal with its folder lock;
- the runs go through the one case pipeline, :class:`bmh.case.Case` (one parsed base case,
  variants on its arrays).
"""

from bmh.study.executor import make_executor
from bmh.study.params import ParamDef


def run_study(*args, **kwargs):  # lazy: keeps `import bmh.study` light for workers
    """See :func:`bmh.study.study.run_study`."""
    from bmh.study.study import run_study as _run

    return _run(*args, **kwargs)


def load_study(*args, **kwargs):
    """See :func:`bmh.study.study.load_study`."""
    from bmh.study.study import load_study as _load

    return _load(*args, **kwargs)


__all__ = ["ParamDef", "load_study", "make_executor", "run_study"]
