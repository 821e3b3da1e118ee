"""Worker process of :func:`fdcontrol.spec_tuning.tuned_points`: reads a pickled
``(spec, theta)`` on stdin, writes the pickled result of
:func:`~fdcontrol.spec_tuning.tuned_matrices` on stdout; on ``SIGUSR1`` (sent when it runs
past the ``[tune]`` timeout, before it is killed) writes its stack on stderr. Run as
``python -m fdcontrol.tune_worker`` by the design, not by hand."""

from __future__ import annotations

import faulthandler
import os
import pickle
import signal
import sys

from fdcontrol.spec_tuning import tuned_matrices


def main() -> None:
    if hasattr(signal, "SIGUSR1"):
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    spec, theta = pickle.loads(sys.stdin.buffer.read())
    # the result goes out on the original stdout; anything else written to file descriptor 1
    # while tuning (a builder's print, a native library) goes to stderr instead
    result_fd = os.dup(1)
    sys.stdout.flush()
    os.dup2(2, 1)
    result = tuned_matrices(spec, theta)
    sys.stdout.flush()
    with os.fdopen(result_fd, "wb") as out:
        out.write(pickle.dumps(result))


if __name__ == "__main__":
    main()
