"""Clean stops for every command: Ctrl-C (SIGINT) or SIGTERM ends it promptly, with no process left behind, one
line saying what was kept, and exit status 130.

``cli.main`` runs every command through :func:`run_command`, so a new command gets this for free. A command says
what an interruption keeps with :func:`keep` (a line, or a function that makes the line when the interruption
comes, e.g. after trimming a half-written file); without one the line says that nothing complete was written.

How: SIGINT and SIGTERM raise :class:`Interrupted` (a ``KeyboardInterrupt``) in the main thread, so ``finally``
blocks and context managers close files and workers as usual. In case the main thread is stuck in native code, a
watchdog thread woken through ``signal.set_wakeup_fd`` ends the process after :data:`GRACE_S` seconds anyway (with
the same line and status). Child processes still alive at the end are terminated (SIGTERM, then SIGKILL).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shell's convention
GRACE_S = float(os.environ.get("FIGHTDEMO_INTERRUPT_GRACE", "1.5"))  # seconds from the signal to a forced exit
NOTHING = "nothing complete (the command had not finished)"

Kept = str | Callable[[], str]

_kept: Kept = NOTHING
_lock = threading.Lock()
_reported = False
_deferring = 0  # depth of deferred() sections
_pending: int | None = None  # a signal that came during one


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread by SIGINT or SIGTERM."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


def keep(what: Kept) -> None:
    """What the running command keeps if it is interrupted now: a line, or a function returning it (called once,
    at the interruption, after the command's own cleanup has run)."""
    global _kept
    _kept = what


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back during a short critical section (a video frame handed to ffmpeg, an epoch's
    checkpoint files); a signal that came meanwhile acts when it ends (the watchdog still bounds the wait)."""
    global _deferring, _pending
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
        if not _deferring and _pending is not None:
            signum, _pending = _pending, None
            _raise(signum, None)


def _kept_line() -> str:
    try:
        return _kept() if callable(_kept) else _kept
    except Exception as e:  # the line must come out even if the description fails
        return f"unknown ({type(e).__name__}: {e})"


def complete_lines(path: str | Path) -> int:
    """Cut ``path`` back to its last newline (a line half-written when the signal came goes) and count its lines."""
    path = Path(path)
    if not path.is_file():
        return 0
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end != len(data):
        with path.open("r+b") as f:
            f.truncate(end)
    return data.count(b"\n", 0, end)


def children() -> list[int]:
    """Process ids of this process's descendants (Linux /proc; empty elsewhere)."""
    parent_of: dict[int, int] = {}
    try:
        names = os.listdir("/proc")
    except OSError:
        return []
    for name in names:
        if not name.isdigit():
            continue
        try:
            stat = Path("/proc", name, "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rfind(")") + 2 :].split()
        if len(fields) > 1:
            parent_of[int(name)] = int(fields[1])
    out, todo = [], [os.getpid()]
    while todo:
        p = todo.pop()
        kids = [c for c, q in parent_of.items() if q == p]
        out += kids
        todo += kids
    return out


def stop_children(wait_s: float = 0.5) -> None:
    """SIGTERM every descendant process, then SIGKILL those still alive after ``wait_s``."""
    pids = children()
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in pids:
            try:
                os.kill(pid, sig)
            except OSError:
                pass
        deadline = time.monotonic() + wait_s
        while pids and time.monotonic() < deadline:
            _reap()
            pids = [p for p in pids if _alive(p)]
            if pids:
                time.sleep(0.02)
        if not pids:
            return


def _reap() -> None:
    try:
        while os.waitpid(-1, os.WNOHANG)[0] > 0:
            pass
    except ChildProcessError:
        pass


def _alive(pid: int) -> bool:
    try:
        stat = Path("/proc", str(pid), "stat").read_text()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2 :].split()[0] != "Z"


def _report(signame: str) -> None:
    """Print the one line, once."""
    global _reported
    with _lock:
        if _reported:
            return
        _reported = True
    if "tqdm" in sys.modules:  # end open progress bars' lines first, so the line stands on its own
        for bar in list(getattr(sys.modules["tqdm"].tqdm, "_instances", ())):
            try:
                bar.close()
            except Exception:
                pass
    print(f"fightdemo: interrupted ({signame}); kept: {_kept_line()}", file=sys.stderr, flush=True)


class _Watchdog:
    """Woken by the C-level signal handler through the wakeup fd; forces the exit after GRACE_S."""

    def __init__(self) -> None:
        self.read_fd, self.write_fd = os.pipe()
        os.set_blocking(self.write_fd, False)
        self.done = threading.Event()
        self.old_fd = signal.set_wakeup_fd(self.write_fd, warn_on_full_buffer=False)
        self.thread = threading.Thread(target=self._watch, name="fightdemo-interrupt", daemon=True)
        self.thread.start()

    def _watch(self) -> None:
        while True:
            try:
                b = os.read(self.read_fd, 1)
            except OSError:
                return
            if not b or self.done.is_set():
                return
            if b[0] in (signal.SIGINT, signal.SIGTERM):
                break
        if self.done.wait(GRACE_S):
            return
        _report(signal.Signals(b[0]).name)
        stop_children(0.2)
        os._exit(EXIT_INTERRUPTED)

    def close(self) -> None:
        self.done.set()
        signal.set_wakeup_fd(self.old_fd)
        try:
            os.write(self.write_fd, b"\0")
        except OSError:
            pass
        self.thread.join(1.0)
        os.close(self.read_fd)
        os.close(self.write_fd)


def _raise(signum: int, frame) -> None:
    global _pending
    if _deferring:
        _pending = signum
        return
    # later signals while the first one's cleanup runs are ignored; the watchdog bounds that cleanup
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise Interrupted(signum)


def _interrupt_in(e: BaseException) -> KeyboardInterrupt | None:
    """The interrupt behind ``e``: itself, or one a compiled call wrapped (numba's dispatcher turns a signal that
    lands inside it into a SystemError caused by the interrupt)."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None


def run_command(
    func: Callable[[argparse.Namespace], int | None], args: argparse.Namespace, exit_now: bool = False
) -> int:
    """``func(args)`` with SIGINT/SIGTERM turned into a clean stop: exit status 130 and one line of what was kept.

    With ``exit_now`` (the command line) an interrupted process ends right after that line (``os._exit`` once the
    output is flushed): the interpreter's own shutdown with torch loaded takes about a second more.
    """
    global _kept, _reported, _pending
    _kept, _reported, _pending = NOTHING, False, None
    main = threading.current_thread() is threading.main_thread()
    if not main:
        return int(func(args) or 0)
    old = {s: signal.signal(s, _raise) for s in (signal.SIGINT, signal.SIGTERM)}
    watchdog = _Watchdog()
    try:
        try:
            return int(func(args) or 0)
        except SystemError as wrapped:
            inner = _interrupt_in(wrapped)
            if inner is None:
                raise
            raise inner from None
    except KeyboardInterrupt as e:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        stop_children()
        _report(e.name if isinstance(e, Interrupted) else "SIGINT")
        if exit_now:
            for f in (sys.stdout, sys.stderr):
                try:
                    f.flush()
                except (OSError, ValueError):
                    pass
            os._exit(EXIT_INTERRUPTED)
        return EXIT_INTERRUPTED
    finally:
        watchdog.close()
        for s, h in old.items():
            signal.signal(s, h)
