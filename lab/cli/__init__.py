"""The ``armlaws`` command line (``armlaws.lab.cli:main``); ``python -m armlaws.lab.cli`` too."""

import os
import sys

# What sets numpy's BLAS threads (OpenBLAS reads its own variable, then OpenMP's); a user's value stands.
BLAS_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


def one_blas_thread(environ=None) -> bool:
    """Run numpy's BLAS on one thread in this process and the processes it starts, unless one of
    ``BLAS_VARIABLES`` is set; True if it set it. Called here, before anything imports numpy
    (OpenBLAS reads the variable once, when it loads). armlaws's matrices are small (a joint-space
    model, a horizon of a few hundred), where OpenBLAS's threads cost more than they save
    (``docs/guide/speed.md``, "BLAS threads")."""
    environ = os.environ if environ is None else environ
    if any(name in environ for name in BLAS_VARIABLES):
        return False
    environ["OPENBLAS_NUM_THREADS"] = "1"
    return True


one_blas_thread()

from armlaws.core import stops  # noqa: E402  (after the BLAS threads are set: it imports numpy)

try:
    with stops.held():  # a Ctrl-C inside an import's module-lock callback would be ignored and lost
        from armlaws.lab.cli.app import build_parser, main
except KeyboardInterrupt:  # Ctrl-C while the command's modules load: nothing was read or written yet
    print("armlaws: interrupted while starting; nothing was read or written", file=sys.stderr)
    raise SystemExit(130) from None

__all__ = ["BLAS_VARIABLES", "build_parser", "main", "one_blas_thread"]
