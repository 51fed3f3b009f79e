"""Config sections, one module per feature (each owned by that feature)."""
