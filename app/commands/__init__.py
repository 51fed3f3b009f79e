"""Command modules; see app/cli.py for the convention."""
