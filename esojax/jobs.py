"""What the long commands (``generate``, ``train``, ``fit``) share: an ``out`` they cannot write
refused before any work, and Ctrl-C as one line saying what was kept.

A long job writes every file atomically and resumes from what it finished, so an interrupt
loses at most the unit in progress (a shard, an epoch). :class:`Interrupted` carries the line
the console script prints for it (``esojax.cli``: exit code 130, no traceback);
:func:`deferred_interrupts` holds Ctrl-C back while a checkpoint is saved, so that Orbax's
asynchronous save either finishes or never starts.
"""

from __future__ import annotations

import contextlib
import gc
import os
import signal
import threading
from pathlib import Path

from esojax import io

# Internal: the long commands' shared machinery; importable, not for users.
__all__: list[str] = []


class Interrupted(KeyboardInterrupt):
    """Ctrl-C in a long job: ``str()`` is what was interrupted, what is kept, how to resume."""

    def __init__(self, what: str, kept: str, resume: str = "the same command resumes"):
        super().__init__(f"interrupted {what}; {kept}; {resume}")
        self.what, self.kept, self.resume = what, kept, resume

    def __str__(self) -> str:
        return self.args[0]


@contextlib.contextmanager
def deferred_interrupts():
    """Hold SIGINT back for the body (a checkpoint's save and digest) and deliver it after.

    Only in the main thread, where Python runs signal handlers; elsewhere the body runs as is.
    A body that raises keeps its own exception (the interrupt is then moot).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if received:
        if callable(previous):
            previous(signal.SIGINT, None)  # Python's own: raises KeyboardInterrupt here
        elif previous == signal.SIG_DFL:
            signal.raise_signal(signal.SIGINT)


def on_interrupt(signum, frame) -> None:
    """Python's own SIGINT handler, but for a KeyboardInterrupt that would land in a garbage
    collector callback (JAX has one): Python prints it as "Exception ignored" and goes on. Such
    a signal is sent again a moment later, to land in the job's own code."""
    callbacks = {getattr(cb, "__code__", None) for cb in gc.callbacks}
    while frame is not None:
        if frame.f_code in callbacks:
            threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
            return
        frame = frame.f_back
    raise KeyboardInterrupt


@contextlib.contextmanager
def interruptible():
    """Ctrl-C as a KeyboardInterrupt in the job's code for the body (the run of a long command),
    never swallowed by a garbage collector callback; Python's handler again after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, on_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def require_writable_dir(path: str | os.PathLike, key: str = "out") -> Path:
    """``path`` as an absolute :class:`Path` that is, or can be made, a directory this process
    writes into (:func:`esojax.io.require_writable_dir`); nothing is created. Checked before any work.

    Raises:
      ValueError: one line naming ``key=path`` and the problem, then ``use another <key>``.
    """
    try:
        return io.require_writable_dir(Path(path).absolute(), key)
    except OSError as exc:
        raise ValueError(f"{exc}: use another {key}") from None
