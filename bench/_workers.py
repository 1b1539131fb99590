"""What the suites in bench/ share about their worker processes."""

from __future__ import annotations

import os


def one_process_per_core() -> None:
    """Caps BLAS and OpenMP at one thread each (unless the caller set them), since the suites
    parallelise by process and threads on top would oversubscribe the cores."""
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")
