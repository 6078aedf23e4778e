"""Logging for stage entry points: Python logging and native libraries' output to one file."""
from __future__ import annotations

import contextlib
import logging
import os
import sys
from pathlib import Path
from typing import Callable

from .io import InputError, atomic_path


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
    log_path = Path(log_path)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    log_path.write_text("")
    failed = log_path.with_suffix(".failed")
    failed.unlink(missing_ok=True)
    with _native_output_to(log_path) as console_fd:
        logging.basicConfig(level=logging.INFO, force=True, stream=sys.stderr,
                            format="%(asctime)s %(levelname)s %(name)s: %(message)s")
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
    with atomic_path(path) as tmp:
        tmp.write_text(" ".join(message.split()) + "\n")
