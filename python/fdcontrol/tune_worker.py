"""Worker process of :func:`fdcontrol.design_spec.tuned_points`: reads a pickled
``(spec, theta)`` on stdin, writes the pickled result of
:func:`~fdcontrol.design_spec.tuned_matrices` on stdout. Run as
``python -m fdcontrol.tune_worker`` by the design, not by hand."""

from __future__ import annotations

import pickle
import sys

from fdcontrol.design_spec import tuned_matrices


def main() -> None:
    spec, theta = pickle.loads(sys.stdin.buffer.read())
    result = tuned_matrices(spec, theta)
    sys.stdout.buffer.write(pickle.dumps(result))


if __name__ == "__main__":
    main()
