"""``python -m shoal`` runs the command line."""

from .cli import run

run()
