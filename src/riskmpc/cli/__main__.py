"""`python -m riskmpc.cli`: the command line (the ROS 1 bridge re-executes itself so)."""

from riskmpc.cli import app

app()
