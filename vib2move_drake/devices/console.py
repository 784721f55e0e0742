"""Timestamped, levelled log lines for the programs that run unattended.

The relay (``vib2move relay``, on the Raspberry Pi) and the runner
(``vib2move run`` / ``sim``) report what they do through Python's
``logging`` under the ``vib2move`` logger, one line each::

    2026-03-02 14:05:11.207 INFO    vib2move.relay: relay ON (commanded, seq 3)

on standard error, so that standard output keeps the results (a run's
outcome, ``--json``).  Results stay ``print``.  No Drake here (the Pi).
"""

import logging
import sys

#: The name every vib2move logger starts with.
ROOT = "vib2move"
#: The line format: local time to the millisecond, level, logger, message.
FORMAT = "%(asctime)s.%(msecs)03d %(levelname)-7s %(name)s: %(message)s"
DATE_FORMAT = "%Y-%m-%d %H:%M:%S"
#: --log-level choices.
LEVELS = ("debug", "info", "warning", "error")


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a line is logged (so that
    a redirected or captured stderr gets it)."""

    def __init__(self):
        super().__init__(sys.stderr)

    def emit(self, record):
        self.stream = sys.stderr
        super().emit(record)


def configure_logging(level: str = "info") -> logging.Logger:
    """Sets up the ``vib2move`` logger: one handler on standard error with
    FORMAT, at ``level`` (one of LEVELS); calling it again replaces the
    handler (no line is written twice).  Returns the logger."""
    if str(level).lower() not in LEVELS:
        raise ValueError(f"log level {level!r} is not one of {list(LEVELS)}")
    logger = logging.getLogger(ROOT)
    for handler in list(logger.handlers):
        if isinstance(handler, _StderrHandler):
            logger.removeHandler(handler)
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter(FORMAT, DATE_FORMAT))
    logger.addHandler(handler)
    logger.setLevel(str(level).upper())
    logger.propagate = False
    return logger


def get_logger(name: str) -> logging.Logger:
    """The logger ``vib2move.<name>``."""
    return logging.getLogger(f"{ROOT}.{name}")
