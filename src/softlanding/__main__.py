"""``python -m softlanding`` runs the command-line interface."""

from softlanding.cli import main

main()
