"""Sub-command groups of the `riskmpc` command line (each a typer app that cli.py mounts)."""
