"""``python -m softlanding.cli`` runs the command-line interface."""

from softlanding.cli import main

main()
