"""The editor's side of armscript: the analysis of one open document (``analysis``), the answers
an editor asks for (``features``: hover, completion, definitions, references, the outline,
formatting) and the language server that speaks LSP over stdio (``server``, needs the ``lsp``
extra: pygls)."""
