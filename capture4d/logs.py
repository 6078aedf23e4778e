"""Logging for stage entry points: Python logging and native libraries' output to one file,
the native thread pools sized to the rule's ``threads``, and progress lines for long loops.

This module imports nothing heavy at the top: ``scripts/_checkout.py`` calls
:func:`limit_threads` before numpy or torch are imported, which is when OpenMP and BLAS
read their settings.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
import time
from pathlib import Path
from collections.abc import Callable


THREAD_VARIABLES = (
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)
# Idle OpenMP workers sleep instead of spinning: a spinning worker descheduled on a shared
# machine burns the CPU its siblings need.
PASSIVE_WAIT = {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": "0", "KMP_BLOCKTIME": "0"}


def limit_threads(threads: int) -> None:
    """Size OpenMP, BLAS and PyTorch to ``threads`` and make idle workers sleep.

    Call it before numpy or torch is imported (environment variables are read when a
    library loads); torch, if already imported, is set directly.
    """
    threads = max(1, int(threads))
    os.environ.update({name: str(threads) for name in THREAD_VARIABLES})
    os.environ.update(PASSIVE_WAIT)
    _torch_threads()


def _torch_threads() -> None:
    """PyTorch's intra- and inter-op pools to OMP_NUM_THREADS, where both are known."""
    torch = sys.modules.get("torch")
    threads = os.environ.get("OMP_NUM_THREADS")
    if torch is None or threads is None:
        return
    torch.set_num_threads(int(threads))
    with contextlib.suppress(RuntimeError):  # settable once, before any inter-op work
        torch.set_num_interop_threads(int(threads))


class Progress:
    """Progress of a long loop, one log line at most every ``every_s`` seconds.

    ``progress(step, loss=1.2)`` logs ``<what>: <step>/<total> <unit>, loss 1.2`` when the
    last line is ``every_s`` old (and on the first call, so a user sees the loop start);
    ``progress.done(...)`` always logs, with the elapsed time.
    """

    def __init__(
        self,
        what: str,
        total: int | None = None,
        unit: str = "iterations",
        every_s: float = 3.0,
        log: logging.Logger | None = None,
    ):
        self.what, self.total, self.unit, self.every_s = what, total, unit, every_s
        self.log = log or logging.getLogger("capture4d")
        self.start = time.monotonic()
        self.last: float | None = None

    def _line(self, step: int, figures: dict) -> str:
        count = f"{step}/{self.total}" if self.total is not None else f"{step}"
        extra = "".join(f", {k} {v:.6g}" if isinstance(v, float) else f", {k} {v}" for k, v in figures.items())
        return f"{self.what}: {count} {self.unit}{extra}"

    def __call__(self, step: int, **figures) -> None:
        now = time.monotonic()
        if self.last is None or now - self.last >= self.every_s:
            self.last = now
            self.log.info("%s (%.1f s)", self._line(step, figures), now - self.start)

    def done(self, step: int, **figures) -> None:
        self.log.info("%s, done in %.1f s", self._line(step, figures), time.monotonic() - self.start)


@contextlib.contextmanager
def heartbeat(what: str, every_s: float = 3.0, log: logging.Logger | None = None):
    """Log ``<what>: running (<elapsed> s)`` every ``every_s`` seconds while the block runs, from a
    thread: for a long native call (MeshLab's decimation) whose own progress lines carry no
    time. The call must release the GIL, as pymeshlab's filters do."""
    log = log or logging.getLogger("capture4d")
    start, stop = time.monotonic(), threading.Event()

    def beat() -> None:
        while not stop.wait(every_s):
            log.info("%s: running (%.1f s)", what, time.monotonic() - start)

    thread = threading.Thread(target=beat, name="heartbeat", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


@contextlib.contextmanager
def _native_output_to(path: Path):
    """Send file descriptors 1 and 2 (COLMAP's and MeshLab's C++ output) to ``path``."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(path, "a") as log_file:
        os.dup2(log_file.fileno(), 1)
        os.dup2(log_file.fileno(), 2)
        try:
            yield saved[1]
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def run_stage(log_path: str | Path, main: Callable[[], None]) -> None:
    """Run ``main`` with its log in ``log_path``.

    Bad input (:class:`InputError`) ends the job with its one-line message, in the log
    and on the console; anything else is logged with its traceback and re-raised. A failure
    is also recorded beside the log (``<log>.failed``, one line; removed when the stage next
    succeeds), which Snakemake does not delete, so that the dataset statistics can list it.
    """
    from .io import InputError  # here, not at the top: it loads numpy, which limit_threads must precede

    _torch_threads()  # a script imports torch after limit_threads ran: set its pools now
    log_path = Path(log_path)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    log_path.write_text("")
    failed = log_path.with_suffix(".failed")
    failed.unlink(missing_ok=True)
    with _native_output_to(log_path) as console_fd:
        logging.basicConfig(
            level=logging.INFO, force=True, stream=sys.stderr, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
        )
        logging.captureWarnings(True)
        log = logging.getLogger("capture4d")
        try:
            main()
        except InputError as err:
            log.error("%s", err)
            os.write(console_fd, f"capture4d: {err}\n".encode())
            _record_failure(failed, str(err))
            raise SystemExit(1) from None
        except Exception as err:
            log.exception("stage failed")
            _record_failure(failed, f"{type(err).__name__}: {err} (traceback in {log_path})")
            raise


def _record_failure(path: Path, message: str) -> None:
    from .io import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(" ".join(message.split()) + "\n")
