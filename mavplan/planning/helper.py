"""The helper process of :mod:`mavplan.planning.beside`: :func:`serve` on the socket FD it is given.

It loads the compiled kernels, says :data:`~mavplan.planning.beside.READY` on the socket FD,
then answers each call ``(seq, fn, args, kw)`` with ``(seq, True, value)`` or ``(seq, False,
error)``, until the socket's end of file: its caller has closed it or has gone. Ctrl-C in a
terminal reaches the whole process group: the helper leaves it to its caller and ends with it.
"""

from __future__ import annotations

import signal
from multiprocessing.connection import Connection


def serve(fd: int) -> int:
    """Answer calls on socket ``fd`` until its end of file: the exit code (0)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # (also set before the imports that lead here)
    conn = Connection(fd)
    from .beside import READY
    from .pipeline import warm_up

    warm_up()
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
