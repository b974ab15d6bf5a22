"""armscript.interpreter: parse, check, plan, compile, diagnostics and the ``arm`` CLI."""
