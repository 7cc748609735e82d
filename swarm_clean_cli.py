"""The ``swarm-clean`` console script's entry point.

It lives outside the package so that a Ctrl-C while the package is still importing (``swarm_clean``
chooses its OpenGL backend at import, probing EGL and OSMesa for ~50 ms) ends in one line and exit
code 130, as a Ctrl-C at any later moment does (``swarm_clean.interfaces.cli``).
"""

import shlex
import signal
import sys


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _interrupted(error: BaseException | None) -> bool:
    """Whether ``error`` is a Ctrl-C, or an extension's failed import caused by one (pybind11's ImportError)."""
    while error is not None and not isinstance(error, KeyboardInterrupt):
        error = error.__cause__ or error.__context__
    return error is not None


def main() -> int:
    """Imports the command line and runs it; SIGTERM stops it as Ctrl-C does, from this first moment on."""
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        from swarm_clean.interfaces.cli import main as cli_main
    except (KeyboardInterrupt, ImportError) as error:
        if not _interrupted(error):
            raise
        print("swarm-clean: interrupted while starting, before it did anything; run it again with "
              f"{shlex.join(['swarm-clean', *sys.argv[1:]])}", file=sys.stderr)
        return 130
    code = cli_main()
    # The command is done and has said so: a stop from here on could only cut into the interpreter's
    # teardown (atexit handlers, threads being joined), which printed "KeyboardInterrupt:" after it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    return code
