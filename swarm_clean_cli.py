"""The ``swarm-clean`` console script's entry point.

It lives outside the package so that a Ctrl-C while the package is still importing (``swarm_clean``
chooses its OpenGL backend at import, probing EGL and OSMesa for ~50 ms) ends in one line and exit
code 130, as a Ctrl-C at any later moment does (``swarm_clean.interfaces.cli``).
"""

import sys


def main() -> int:
    """Imports the command line and runs it."""
    try:
        from swarm_clean.interfaces.cli import main as cli_main
    except KeyboardInterrupt:
        print("swarm-clean: interrupted", file=sys.stderr)
        return 130
    return cli_main()
