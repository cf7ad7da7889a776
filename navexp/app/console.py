"""Standard output that may be a pipe whose reader went away (``python -m navexp.run -m ... | head -1``).

Python ignores SIGPIPE, so a write to such a pipe raises ``BrokenPipeError`` instead of ending the process:
the one-line result of a finished run would turn it into a failed job, the closing summary of a sweep into a
crash, and the interpreter's final flush into an "Exception ignored" message. Here a closed output is
*silenced* (its file descriptor pointed at ``/dev/null``, so later writes and the exit flush succeed), and a
sweep can ask whether its output is gone (``poll`` reports POLLERR/POLLHUP on the write end of a pipe without
readers) to stop as after SIGPIPE.
"""
from __future__ import annotations

import os
import select
import sys

__all__ = ["write_line", "silence", "output_gone"]

_silenced: set = set()  # file descriptors pointed at /dev/null by silence()


def silence(stream) -> None:
    """Point ``stream``'s file descriptor at /dev/null (what is still buffered goes there too)."""
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):  # not a real file (pytest's capture, StringIO)
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, fd)
    finally:
        os.close(null)
    _silenced.add(fd)
    try:
        stream.flush()
    except (OSError, ValueError):
        pass


def write_line(line: str, stream=None) -> None:
    """Print ``line`` and flush (a sweep's result lines arrive as the jobs finish, not when a worker exits);
    an output whose reader went away is silenced instead of raising."""
    stream = stream or sys.stdout
    try:
        print(line, file=stream, flush=True)
    except BrokenPipeError:
        silence(stream)


def output_gone(stream=None) -> bool:
    """True when ``stream`` (stdout by default) was silenced or is a pipe/socket/terminal whose other end
    closed; it is then silenced. Never blocks."""
    stream = stream or sys.stdout
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return False
    if fd in _silenced:
        return True
    p = select.poll()
    p.register(fd, select.POLLOUT)
    try:
        events = p.poll(0)
    except OSError:
        return False
    if any(ev & (select.POLLERR | select.POLLHUP) for _fd, ev in events):
        silence(stream)
        return True
    return False
