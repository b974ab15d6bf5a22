"""Views of a plan: pictures (``plotting``, matplotlib imported lazily by the CLI only)."""
