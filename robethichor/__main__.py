"""``python -m robethichor`` runs the command line."""

from robethichor.cli import run

run()
