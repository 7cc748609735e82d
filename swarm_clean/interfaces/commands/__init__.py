"""Subcommands of the ``swarm-clean`` CLI, one module each.

Each module defines ``register(subparsers)``, which adds its subcommand(s) with
``parser.set_defaults(run=FUNCTION)``; FUNCTION(args) returns an exit code. ``cli.py`` finds
every module here (but _private ones, which hold shared flags), so a new subcommand never edits
another module.
"""
