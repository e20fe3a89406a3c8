"""The helper process of :mod:`mavplan.planning.beside`: :func:`serve` on the socket FD it is given.

It loads the compiled kernels, says :data:`~mavplan.planning.beside.READY` on the socket FD,
then answers each call ``(seq, fn, args, kw)`` with ``(seq, True, value)`` or ``(seq, False,
error)``, until the socket's end of file: its caller has closed it or has gone. Ctrl-C in a
terminal reaches the whole process group: the helper leaves it to its caller and ends with it.
"""

from __future__ import annotations

import signal
from multiprocessing.connection import Connection


def _warm_heap() -> None:
    """``--paper``'s plan a few times on a paper-like field (100 threats in 400 km): the
    allocator's heap grown to a plan's size before the first call (its first ten answers
    took 1.3x as long otherwise)."""
    import numpy as np

    from .paper_start import paper_plan
    from .roadmap import build_roadmap
    from .survivability import ThreatField

    rng = np.random.default_rng(0)
    f = ThreatField.from_arrays(rng.uniform(0, 400, (100, 2)), rng.uniform(5, 20, 100), np.ones(100))
    lo, hi = np.zeros(2), np.full(2, 400.0)
    rm = build_roadmap(f.xy_km, lo, hi, (10.0, 10.0), (390.0, 390.0))
    a, b = rm.nodes_km[rm.edges[:, 0]], rm.nodes_km[rm.edges[:, 1]]
    for _ in range(5):
        paper_plan(rm, np.hypot(*(b - a).T), f, lo, hi, worst=False, length_weight=0.0, rel_tol=1e-5, search="global")


def serve(fd: int) -> int:
    """Answer calls on socket ``fd`` until its end of file: the exit code (0)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # (also set before the imports that lead here)
    conn = Connection(fd)
    from .beside import READY
    from .pipeline import warm_up

    warm_up()
    _warm_heap()
    try:
        conn.send(READY)
        while True:
            try:
                seq, fn, args, kw = conn.recv()
            except EOFError:
                return 0
            try:
                answer = (seq, True, fn(*args, **kw))
            except Exception as e:
                answer = (seq, False, e)
            try:
                conn.send(answer)
            except (TypeError, AttributeError, ValueError) as e:  # (an error that does not pickle)
                conn.send((seq, False, RuntimeError(f"{type(answer[2]).__name__}: {answer[2]} ({e})")))
    except (BrokenPipeError, ConnectionResetError, EOFError):
        return 0
    finally:
        conn.close()
