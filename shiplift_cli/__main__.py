"""``python -m shiplift_cli`` runs the CLI."""

from shiplift_cli.commands.main import entry

entry()
