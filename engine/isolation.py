"""Blocks run in a child process, and what a Ctrl-C means to a run.

:class:`IsolatedBlock` runs one numeric (Python-evaluated) block in a child Python process:
the child rebuilds the block from its class and parameters and then answers ``start``,
``outputs``, ``update`` and ``stop`` requests over a pair of pipes (length-prefixed pickles).
Whatever the block's code does -- a segmentation fault, ``abort()``, ``os._exit``, a hang --
happens in the child: the parent sees the pipe close (or no answer within ``timeout`` s of wall
time) and raises a :class:`SimulationError` naming the block, the call, the simulated time and
how the child ended (e.g. ``killed by signal SIGSEGV``). The engine keeps the samples before
that tick, as for any failing block.

The child ignores SIGINT (a terminal's Ctrl-C goes to the whole process group): the parent
waits for each answer in ``select``, which a Ctrl-C interrupts, and then kills the child. The
child gets SIGKILL when its parent dies (``PR_SET_PDEATHSIG`` on Linux). Its temporary folder
(``TMPDIR`` of the child: an FMU's extraction goes there) is removed by the parent on every
way out, including a child that crashed; after a crash of the parent itself, by the next
isolated block's start (:func:`remove_stale_folders`).

An isolated block is no sandbox: the child runs as the same user. It contains crashes and
hangs, not malice.

Interrupts: :func:`note_sigint` is called by the command line's SIGINT handler, so that a
``KeyboardInterrupt`` raised by a block's own code can be told from the user's Ctrl-C
(:func:`sigint_seen`). :class:`RunInterrupted` is the ``KeyboardInterrupt`` a run raises when
interrupted, carrying the samples computed before (``results``, status ``interrupted``).
SIGTERM alike: the command line's handler calls :func:`note_sigterm` and raises
:class:`Terminated` (no ``KeyboardInterrupt``: code that catches Ctrl-C does not take it); a run
it stops raises :class:`RunTerminated` with the samples so far (status ``interrupted``, its
``signal`` SIGTERM). :func:`stopped_run` makes the one or the other.

Crashes in this process: :func:`crash_report` (used by ``coordsim run`` around a run whose
``python`` blocks or FMUs run in the process) turns on :mod:`faulthandler` into a pipe read by a
small watcher process, which outlives a segfault or abort and prints Python's traceback of the
crash followed by the names of those blocks and the advice to set ``isolate: true``.
"""
from __future__ import annotations

import contextlib
import os
import pickle
import signal
import struct
import sys
import time
from pathlib import Path

from .errors import SimulationError

_HEADER = struct.Struct("<Q")
_state = {"sigints": 0, "sigterms": 0, "last": None}


def note_sigint() -> None:
    """Record that a real SIGINT arrived (called from a SIGINT handler)."""
    _state["sigints"] += 1
    _state["last"] = "SIGINT"


def note_sigterm() -> None:
    """Record that a SIGTERM arrived (called from a SIGTERM handler, which then raises
    :class:`Terminated`)."""
    _state["sigterms"] += 1
    _state["last"] = "SIGTERM"


def sigint_count() -> int:
    """How many stop signals (real SIGINTs and SIGTERMs) :func:`note_sigint` and
    :func:`note_sigterm` recorded: a run compares it before and after a call that may have
    swallowed the exception the signal's handler raised (a CasADi call turns one raised inside
    it into a ``RuntimeError`` or ``SystemError``)."""
    return _state["sigints"] + _state["sigterms"]


def sigint_seen() -> bool:
    """Whether a real SIGINT was recorded by :func:`note_sigint` (since the process started)."""
    return _state["sigints"] > 0


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C; ``results``: the samples of the chunks completed before it
    (``info['status'] == 'interrupted'``), or None."""

    def __init__(self, results=None):
        super().__init__("interrupted")
        self.results = results


class Terminated(BaseException):
    """SIGTERM, raised in the main thread by the command line's handler so that ``finally``
    blocks and context managers run (temporary files removed, locks released)."""


class RunTerminated(Terminated):
    """A run stopped by SIGTERM; ``results`` as for :class:`RunInterrupted`."""

    def __init__(self, results=None):
        super().__init__("terminated")
        self.results = results


def stopped_run(results, done: int, total: int) -> BaseException:
    """The exception that ends a run stopped by a signal after ``done`` of ``total`` ticks,
    carrying ``results`` (whose info gets ``status: interrupted``, the ``signal`` and the
    reason as ``error``): :class:`RunTerminated` when the last stop signal recorded was a
    SIGTERM, else :class:`RunInterrupted` (Ctrl-C)."""
    sig = "SIGTERM" if _state["last"] == "SIGTERM" else "SIGINT"
    how = "terminated (SIGTERM)" if sig == "SIGTERM" else "interrupted (Ctrl-C)"
    results.info.update(status="interrupted", signal=sig, error=f"{how} after {done} of {total} ticks")
    return RunTerminated(results) if sig == "SIGTERM" else RunInterrupted(results)


def user_interrupt(exc: BaseException) -> bool:
    """True for a ``KeyboardInterrupt`` raised by a block's own code rather than by a real
    SIGINT: always in an isolated child (it ignores SIGINT), else when none was recorded by
    :func:`note_sigint` while a SIGINT handler that records them is installed."""
    if not isinstance(exc, KeyboardInterrupt) or isinstance(exc, RunInterrupted):
        return False
    if os.environ.get("COORDSIM_ISOLATED_CHILD") == "1":
        return True
    return getattr(signal.getsignal(signal.SIGINT), "records_sigint", False) and not sigint_seen()


# -- crashes in this process ---------------------------------------------------------------
def in_process_blocks(diagram) -> list[str]:
    """The blocks of ``diagram`` (a read :class:`~coordsim.engine.diagram.reader.Diagram`) that
    could run in a child process (their type declares an ``isolate`` parameter: ``python``
    blocks, imported FMUs) but run in this one: a crash of their code ends the process."""
    from .block import REGISTRY

    names = []
    for spec in diagram.blocks:
        cls = REGISTRY.get(spec.type)
        if cls is not None and any(p.name == "isolate" for p in cls.PARAMS) and spec.params.get("isolate") is not True:
            names.append(spec.name)
    return names


_WATCHER = r"""
import os, sys
fd, data = int(sys.argv[1]), b""
while True:
    try:
        chunk = os.read(fd, 65536)
    except InterruptedError:
        continue
    if not chunk:
        break
    data += chunk
if data:
    os.write(2, data + sys.argv[2].encode())
"""


def crash_advice(names: list[str]) -> str:
    """What :func:`crash_report` prints after Python's report of a fatal crash of this process."""
    listed = ", ".join(f"'{n}'" for n in names)
    return (f"error: the run crashed (the fatal error above; its traceback shows where). The blocks {listed} "
            f"run inside this process: set `isolate: true` on one that may crash to run it in a child process, "
            f"where a crash or hang is that block's located failure (exit 2) with the samples before it "
            f"written.\n")


@contextlib.contextmanager
def crash_report(names: list[str]):
    """Within the block, a fatal crash of this process (segfault, abort, bus error, illegal
    instruction) prints Python's traceback of every thread (:mod:`faulthandler`) and, when
    ``names`` lists blocks running in this process (:func:`in_process_blocks`), the advice of
    :func:`crash_advice`. The traceback goes into a pipe read by a small watcher process (a new
    session: a terminal's Ctrl-C does not reach it), which outlives the crash and writes it and
    the advice to this process's stderr; after a normal end the pipe closes empty and the watcher
    exits without a word. faulthandler's earlier state is restored on the way out."""
    import faulthandler
    import subprocess

    was = faulthandler.is_enabled()
    if not names:
        if not was:
            faulthandler.enable(file=sys.__stderr__ or sys.stderr, all_threads=True)
        try:
            yield
        finally:
            if not was:
                faulthandler.disable()
        return
    read_end, write_end = os.pipe()
    try:
        watcher = subprocess.Popen([sys.executable, "-I", "-S", "-c", _WATCHER, str(read_end), crash_advice(names)],
                                   pass_fds=(read_end,), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                   start_new_session=True, close_fds=True)
    except OSError:  # no watcher: the traceback alone, on stderr
        os.close(read_end)
        os.close(write_end)
        with crash_report([]):
            yield
        return
    os.close(read_end)
    sink = os.fdopen(write_end, "wb", buffering=0)
    faulthandler.enable(file=sink, all_threads=True)
    try:
        yield
    finally:
        faulthandler.disable()
        if was:
            faulthandler.enable(file=sys.__stderr__ or sys.stderr, all_threads=True)
        sink.close()  # EOF, nothing written: the watcher ends quietly (reaped by subprocess later;
        # not waited for: its start-up would add tens of ms to every run)
        del watcher


# -- a call that does not return -----------------------------------------------------------
def _stuck_block(frame, blocks_dir: str):
    """The block whose code ``frame`` (the main thread's innermost Python frame) or a frame
    around it is running: the ``self`` of the innermost frame in ``blocks_dir``; None if the
    thread is not inside a block's method (our own C chunk, say)."""
    from .block import Block

    while frame is not None:
        if frame.f_code.co_filename.startswith(blocks_dir):
            me = frame.f_locals.get("self")
            if isinstance(me, Block):
                return me.name
        frame = frame.f_back
    return None


@contextlib.contextmanager
def stuck_call_watchdog(suspects=(), grace: float = 1.0, native_grace: float = 2.0):
    """Within the block (in the main thread, with the command line's signal handlers, which call
    :func:`note_sigint` / :func:`note_sigterm`), a Ctrl-C or SIGTERM that Python cannot handle
    because the main thread is stuck in a call into native code still ends the process: a thread
    reads the signal numbers from :func:`signal.set_wakeup_fd`; if the handler has not run
    ``grace`` s later and the main thread is inside a block's method (an in-process FMU's
    ``doStep`` or a python block's C call that never returns), or ``native_grace`` s later while
    it runs the compiled tick and ``suspects`` (:func:`in_process_blocks`) names blocks the tick
    may be calling (an FMU called from C), or a second signal came meanwhile, it says so on
    stderr and exits with 130 (143 for SIGTERM) without writing results -- the results folder
    keeps what it held. ``isolate: true`` on the block keeps the samples instead. Without
    suspects our own C chunks are short (see :mod:`.simulate`): a single signal waits for them."""
    import select
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    read_end, write_end = os.pipe()
    os.set_blocking(write_end, False)
    try:
        previous = signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)
    except (ValueError, OSError):
        os.close(read_end)
        os.close(write_end)
        yield
        return
    blocks_dir = str(Path(__file__).resolve().parents[1] / "blocks")
    main_id = threading.main_thread().ident
    base = sigint_count()
    stop = threading.Event()
    stops = (int(signal.SIGINT), int(signal.SIGTERM))

    def watch():
        received, first, last = 0, None, None
        while not stop.is_set():
            if select.select([read_end], [], [], 0.1)[0]:
                try:
                    data = os.read(read_end, 64)
                except OSError:
                    return
                for b in data:
                    if b in stops:
                        received += 1
                        last = b
                        first = first if first is not None else time.monotonic()
            if first is None:
                continue
            if sigint_count() - base >= received:  # the handlers ran: the main thread answers
                first = None
                continue
            if time.monotonic() - first < grace:
                continue
            block = _stuck_block(sys._current_frames().get(main_id), blocks_dir)
            waited = time.monotonic() - first
            again = received - (sigint_count() - base) >= 2
            if block is None and not again and not (suspects and waited >= native_grace):
                continue
            what = "SIGTERM" if last == signal.SIGTERM else "Ctrl-C"
            advice = (f"set `isolate: true` on it to run it in a child process, which a {what} ends at once with "
                      f"the samples so far written")
            if block is not None:
                why = (f"block '{block}' has not returned from a call into its code for {waited:.1f} s (stuck in "
                       f"native code); {advice}")
            elif suspects and not again:
                why = (f"the compiled tick has not returned for {waited:.1f} s: a block it calls may be stuck in "
                       f"native code (block {', '.join(repr(n) for n in suspects)}); {advice}")
            else:
                why = f"the run did not answer the {what} within {waited:.1f} s and a second signal came"
            os.write(2, f"interrupted ({what}): {why}. Exiting without writing results.\n".encode())
            os._exit(128 + signal.SIGTERM if last == signal.SIGTERM else 130)

    thread = threading.Thread(target=watch, name="coordsim-interrupt-watchdog", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        try:
            os.write(write_end, b"\0")  # wake the thread's select now rather than at its next poll
        except OSError:
            pass
        thread.join(timeout=1)
        signal.set_wakeup_fd(previous)
        os.close(read_end)
        os.close(write_end)


# -- pipes ----------------------------------------------------------------------------------
def _send(fd: int, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_HEADER.pack(len(data)) + data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _read_exact(fd: int, n: int) -> bytes | None:
    chunks, got = [], 0
    while got < n:
        part = os.read(fd, n - got)
        if not part:
            return None
        chunks.append(part)
        got += len(part)
    return b"".join(chunks)


def _receive(fd: int):
    head = _read_exact(fd, _HEADER.size)
    if head is None:
        raise EOFError
    body = _read_exact(fd, _HEADER.unpack(head)[0])
    if body is None:
        raise EOFError
    return pickle.loads(body)


def _pack_exception(exc: BaseException):
    """An exception as (module, class name, args, attributes, text): rebuilt without calling
    its constructor, so exceptions with keyword-only or extra constructor arguments survive."""
    attrs = {}
    for k, v in getattr(exc, "__dict__", {}).items():
        try:
            pickle.dumps(v)
        except Exception:
            continue
        attrs[k] = v
    try:
        pickle.dumps(exc.args)
        args = exc.args
    except Exception:
        args = (str(exc),)
    return type(exc).__module__, type(exc).__qualname__, args, attrs, f"{type(exc).__name__}: {exc}"


def _unpack_exception(packed) -> BaseException:
    module, qualname, args, attrs, text = packed
    try:
        import importlib

        cls = importlib.import_module(module)
        for part in qualname.split("."):
            cls = getattr(cls, part)
        if not (isinstance(cls, type) and issubclass(cls, BaseException)):
            raise TypeError(qualname)
        if not issubclass(cls, Exception):  # SystemExit etc. in the child are its failures
            return SimulationError(text)
        exc = cls.__new__(cls)
        exc.args = tuple(args)
        exc.__dict__.update(attrs)
        return exc
    except Exception:
        return SimulationError(text)


def _signal_name(code: int) -> str:
    try:
        name = signal.Signals(-code).name
    except ValueError:
        return f"killed by signal {-code}"
    what = {"SIGSEGV": "segmentation fault", "SIGABRT": "abort", "SIGBUS": "bus error",
            "SIGFPE": "floating-point exception", "SIGILL": "illegal instruction",
            "SIGKILL": "killed"}.get(name)
    return f"killed by signal {name}" + (f" ({what})" if what else "")


# -- the parent's side ----------------------------------------------------------------------
def remove_stale_folders(folder: str | os.PathLike | None = None) -> list[Path]:
    """Remove the children's temporary folders (``coordsim-isolated-<parent pid>-*`` in ``folder``,
    default the temporary folder; an isolated FMU's extraction sits inside) whose parent process
    of this user no longer exists: a parent that crashed (a segfault of an in-process block, a
    SIGKILL) could not remove them. Returns what was removed."""
    return remove_orphan_folders("coordsim-isolated-", folder)


def remove_orphan_folders(prefix: str, folder: str | os.PathLike | None = None) -> list[Path]:
    """Remove the folders ``<prefix><pid>-*`` in ``folder`` (default the temporary folder) that
    belong to this user and whose process ``pid`` no longer exists (a process that crashed runs
    no cleanup); never a symlink, another user's folder, or one of a running process. Returns
    what was removed."""
    import shutil
    import tempfile

    removed = []
    base = Path(folder) if folder is not None else Path(tempfile.gettempdir())
    try:
        entries = list(base.glob(f"{prefix}*-*"))
    except OSError:
        return removed
    for entry in entries:
        pid = entry.name[len(prefix):].split("-", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            if entry.is_symlink() or not entry.is_dir() or entry.stat().st_uid != os.getuid():
                continue
            os.kill(int(pid), 0)
            continue  # that process still runs
        except ProcessLookupError:
            pass
        except OSError:  # PermissionError: another user's process of that pid; not ours to judge
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


class IsolatedBlock:
    """A block of class ``cls`` built with ``name``, ``params`` and ``sample_time`` in a child
    process. ``timeout`` [s of wall time] bounds each call (None: unbounded; Ctrl-C still
    works). Calls: :meth:`start` (t0), :meth:`outputs` / :meth:`update` (a
    :class:`~coordsim.engine.block.Context` with numbers), :meth:`close` (always; idempotent).
    """

    def __init__(self, cls: type, name: str, params: dict, sample_time: float | None,
                 timeout: float | None = None):
        import shutil
        import subprocess
        import tempfile
        self.name = name
        self.timeout = timeout if timeout and timeout > 0 else None
        remove_stale_folders()
        self.tmp = Path(tempfile.mkdtemp(prefix=f"coordsim-isolated-{os.getpid()}-"))
        env = dict(os.environ, TMPDIR=str(self.tmp), COORDSIM_ISOLATED_CHILD="1")
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", "from coordsim.engine.isolation import _serve; _serve()",
                 str(to_child_r), str(from_child_w), str(os.getpid())],
                pass_fds=(to_child_r, from_child_w), stdin=subprocess.DEVNULL, stdout=2, env=env,
                close_fds=True)
        except BaseException:
            for fd in (to_child_r, from_child_w, self._to_child, self._from_child):
                os.close(fd)
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise
        finally:
            if getattr(self, "proc", None) is not None:
                os.close(to_child_r)
                os.close(from_child_w)
        self._busy = False
        self._closed = False
        self.call("build", f"{cls.__module__}", cls.__qualname__, name, params, sample_time, t=None,
                  timeout=max(60.0, self.timeout or 0.0))

    @property
    def pid(self) -> int:
        return self.proc.pid

    def call(self, method: str, *args, t: float | None, timeout: float | None = "default"):
        """Send one request and wait for its answer; a child that dies or does not answer in
        time is a :class:`SimulationError`; an exception of the block is raised as itself."""
        import select
        if self._closed:
            raise SimulationError(f"block '{self.name}': its isolated process has ended")
        limit = self.timeout if timeout == "default" else timeout
        self._busy = True
        try:
            _send(self._to_child, (method, args))
        except (BrokenPipeError, OSError):
            raise self._died(method, t) from None
        deadline = None if limit is None else time.monotonic() + limit
        while True:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([self._from_child], [], [], wait)  # Ctrl-C interrupts this
            if ready:
                break
            if deadline is not None and time.monotonic() >= deadline:
                self._kill()
                at = "" if t is None else f" at t = {t:.6g} s"
                raise SimulationError(f"block '{self.name}'{at}: {method} did not return within {limit:g} s "
                                      f"of wall time (a hang?); its isolated process was killed")
        try:
            kind, value = _receive(self._from_child)
        except (EOFError, OSError):
            raise self._died(method, t) from None
        self._busy = False
        if kind == "ok":
            return value
        raise _unpack_exception(value)

    def _died(self, method: str, t: float | None) -> SimulationError:
        import subprocess
        try:
            code = self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._kill()
            code = self.proc.returncode
        self._finish()
        how = _signal_name(code) if code is not None and code < 0 else f"exited with status {code}"
        at = "" if t is None else f" at t = {t:.6g} s"
        return SimulationError(f"block '{self.name}'{at}: its isolated process (pid {self.proc.pid}) {how} "
                               f"during {method}")

    def _kill(self) -> None:
        import subprocess
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass
        self._finish()

    def _finish(self) -> None:
        import shutil
        if not self._closed:
            self._closed = True
            for fd in (self._to_child, self._from_child):
                try:
                    os.close(fd)
                except OSError:
                    pass
        shutil.rmtree(self.tmp, ignore_errors=True)

    def start(self, t0: float) -> None:
        self.call("start", float(t0), t=float(t0))

    def outputs(self, ctx) -> dict:
        return self.call("outputs", *_ctx_args(ctx), t=float(ctx.t))

    def update(self, ctx):
        return self.call("update", *_ctx_args(ctx), t=float(ctx.t))

    def close(self) -> None:
        """Stop the block in the child (when it is idle and alive) and end the child; the
        child's temporary folder is removed whatever happened."""
        import shutil
        import subprocess
        if self._closed:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return
        if self._busy:  # a call was interrupted (Ctrl-C) or failed half-way: the child may be stuck in it
            self._kill()
            return
        try:
            if not self._busy and self.proc.poll() is None:
                try:
                    self.call("stop", t=None, timeout=10.0)
                except SimulationError:
                    pass
                except Exception:
                    pass
        finally:
            if not self._closed:
                try:
                    os.close(self._to_child)  # EOF: the child's loop ends
                except OSError:
                    pass
                try:
                    self.proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    pass
                except KeyboardInterrupt:
                    self._kill()
                    raise
                self._kill()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


def _ctx_args(ctx):
    import numpy as np

    def arr(v):
        return None if v is None else np.asarray(v, dtype=float)

    return (float(ctx.t), float(ctx.k), arr(ctx.x), arr(ctx.z), {k: arr(v) for k, v in ctx.u.items()},
            arr(ctx.w), ctx.dt)


# -- the child's side -----------------------------------------------------------------------
def _die_with_parent(parent: int) -> None:
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except Exception:
        pass
    if os.getppid() != parent:  # the parent died before prctl
        os._exit(1)


def _serve() -> None:
    """The child's loop: ``python -c ... _serve()`` with argv = [read fd, write fd, parent pid]."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    rfd, wfd, parent = (int(a) for a in sys.argv[1:4])
    _die_with_parent(parent)
    import numpy as np

    from .block import Context

    block = None
    while True:
        try:
            method, args = _receive(rfd)
        except EOFError:
            break
        try:
            if method == "build":
                import importlib

                module, qualname, name, params, sample_time = args
                cls = importlib.import_module(module)
                for part in qualname.split("."):
                    cls = getattr(cls, part)
                block = cls(name, params, sample_time)
                value = None
            elif method == "start":
                block.start(*args)
                value = None
            elif method in ("outputs", "update"):
                t, k, x, z, u, w, dt = args
                ctx = Context(t=t, k=k, x=x, z=z, u=u, w=w, dt=dt)
                value = getattr(block, method)(ctx)
                if method == "outputs":
                    value = {p: np.asarray(v, dtype=float) for p, v in value.items()}
                else:
                    value = np.asarray(value, dtype=float)
            elif method == "stop":
                block.stop()
                value = None
            else:
                raise ValueError(f"unknown request {method!r}")
            reply = ("ok", value)
        except BaseException as exc:  # SystemExit, KeyboardInterrupt of user code included
            reply = ("err", _pack_exception(exc))
        _send(wfd, reply)
    if block is not None:
        try:
            block.stop()
        except BaseException:
            pass
    os._exit(0)
