"""``python -m canwire.logger_launch ARGS``: python-can's ``can.logger`` with Ctrl-C handled.

Why: ``can.logger`` writes and closes its file when it gets ``KeyboardInterrupt``, and Python
installs that handler for SIGINT only if SIGINT was not *ignored* when the interpreter
started.  A process started from a shell's background job, ``nohup``, cron or a CI runner
inherits SIGINT ignored, so ``wim site run --can-log`` stopping its capture with SIGINT got no
answer, killed the logger after the timeout, and left an empty BLF (the CAN logger test failed
the same way in the background suite and passed in a terminal).  This restores the handler,
then runs the stock logger unchanged with the same arguments.
"""
from __future__ import annotations

import runpy
import signal
import sys


def main() -> None:
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.argv = ["can.logger", *sys.argv[1:]]
    runpy.run_module("can.logger", run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
