"""Controllers and the pieces of their laws (one module per equation group)."""
