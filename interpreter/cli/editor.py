"""``arm lsp``: the language server for editors (pygls, the ``lsp`` extra), on stdin/stdout."""

from __future__ import annotations

from armscript.robot.errors import UsageError


def register(sub) -> None:
    ls = sub.add_parser("lsp", help="the language server for editors (LSP over stdin/stdout)",
                        description="Speak the Language Server Protocol on stdin/stdout: diagnostics as you "
                        "type (the same check as `arm check`, the dry run included), hover, completion, go "
                        "to definition, references, the outline and formatting. Editors start it; "
                        "editors/vscode has an extension that does. Needs the `lsp` extra "
                        "(pip install 'armscript[lsp]').")
    ls.add_argument("--stdio", action="store_true", help="accepted for editors that pass it (stdio is the only transport)")
    ls.set_defaults(handler=run_lsp)


def run_lsp(args) -> int:
    try:
        from ..editor.server import serve
    except ImportError as exc:
        raise UsageError(f"the language server needs pygls ({exc.name} is not installed)",
                         help="install the extra: pip install 'armscript[lsp]'") from None
    serve()
    return 0
