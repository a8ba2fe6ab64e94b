"""Sub-command groups of the `paperwrap` command."""
