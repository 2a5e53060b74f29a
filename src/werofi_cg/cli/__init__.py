"""Command lines: argument parsing and ``main`` for each command. Library code never imports this package."""
