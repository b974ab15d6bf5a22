"""``arm lsp``: the armscript language server, on pygls (the ``lsp`` extra), over stdio.

Each open document is analysed (``analysis.analyze``: the same check as ``arm check``, dry run
included) when it opens, and again ``DEBOUNCE_S`` after the last change; only that document is
checked again. A request (hover, completion...) on a document changed since its last analysis
analyses it first, so answers always match the text the editor shows. Offsets are converted to
the client's position units (UTF-16 unless it asks for another) by pygls's position codec.
"""

from __future__ import annotations

import asyncio
import functools
import logging
from dataclasses import dataclass

from lsprotocol import types as T
from pygls.exceptions import JsonRpcException, JsonRpcInvalidParams
from pygls.lsp.server import LanguageServer
from pygls.uris import to_fs_path
from pygls.workspace import PositionCodec, ServerTextPosition

from ..language.diagnostics import Diagnostic, Severity
from ..language.source import Span
from . import features as F
from .analysis import Analysis, analyze, light_analysis

DEBOUNCE_S = 0.25  # a change is checked this long after the last keystroke
SOURCE = "armscript"

SYMBOL_KINDS = {"task": T.SymbolKind.Function, "spot": T.SymbolKind.Constant, "let": T.SymbolKind.Variable,
                "param": T.SymbolKind.Variable, "settings": T.SymbolKind.Namespace, "setting": T.SymbolKind.Property,
                "scene": T.SymbolKind.Object, "block": T.SymbolKind.Event, "robot": T.SymbolKind.Module}
COMPLETION_KINDS = {"keyword": T.CompletionItemKind.Keyword, "spot": T.CompletionItemKind.Constant,
                    "let": T.CompletionItemKind.Variable, "param": T.CompletionItemKind.Variable,
                    "task": T.CompletionItemKind.Function, "unit": T.CompletionItemKind.Unit,
                    "setting": T.CompletionItemKind.Property, "word": T.CompletionItemKind.EnumMember}


@dataclass
class _Open:
    """One open document: its last analysis and the version it was made from."""

    analysis: Analysis | None = None
    version: int | None = None
    timer: asyncio.TimerHandle | None = None


class ArmLanguageServer(LanguageServer):
    def __init__(self):
        from armscript.interpreter.planning.timeline import armscript_version

        super().__init__("armscript", armscript_version(), text_document_sync_kind=T.TextDocumentSyncKind.Incremental)
        self.documents: dict[str, _Open] = {}

    # -- analysis ------------------------------------------------------------------------------------
    def text_of(self, uri: str) -> str:
        """The document's text: the editor's, or for one it has not opened the file's ("" when there
        is none, or it is not UTF-8 text: a request about it then finds nothing)."""
        try:
            return self.workspace.get_text_document(uri).source
        except (OSError, UnicodeDecodeError, ValueError):
            return ""

    def analysis_for(self, uri: str, full: bool = True) -> Analysis:
        """The analysis of the document's present text (made now if the text changed since).
        ``full=False`` (completion, as you type): a parse only, when the last check is stale."""
        doc = self.workspace.get_text_document(uri)
        state = self.documents.setdefault(uri, _Open())
        text = self.text_of(uri)
        if state.analysis is not None and state.version == doc.version and state.analysis.text == text:
            return state.analysis
        if not full:
            return light_analysis(text, _path(uri), state.analysis)
        return self.check_now(uri)

    def check_now(self, uri: str) -> Analysis:
        """Analyse the document and publish its diagnostics."""
        doc = self.workspace.get_text_document(uri)
        state = self.documents.setdefault(uri, _Open())
        if state.timer is not None:
            state.timer.cancel()
            state.timer = None
        an = analyze(self.text_of(uri), _path(uri))
        state.analysis, state.version = an, doc.version
        codec = self.workspace.position_codec
        lines = an.text.splitlines(True)
        self.text_document_publish_diagnostics(T.PublishDiagnosticsParams(
            uri=uri, version=doc.version, diagnostics=[to_lsp_diagnostic(d, uri, codec, lines) for d in an.diagnostics]))
        return an

    def check_later(self, uri: str) -> None:
        state = self.documents.setdefault(uri, _Open())
        if state.timer is not None:
            state.timer.cancel()
        state.timer = asyncio.get_running_loop().call_later(DEBOUNCE_S, self._check_if_open, uri)

    def _check_if_open(self, uri: str) -> None:
        if uri in self.documents:
            self.documents[uri].timer = None
            self.check_now(uri)

    def range_of(self, an: Analysis, span: Span) -> T.Range:
        return span_range(span, self.workspace.position_codec, an.text.splitlines(True))

    def offset_of(self, an: Analysis, position: T.Position) -> int:
        """The character offset into ``an``'s text of a client position."""
        lines = an.text.splitlines(True)
        p = self.workspace.position_codec.position_from_client_units(lines, position)
        return sum(len(line) for line in lines[:p.line]) + p.character


def _path(uri: str) -> str:
    return to_fs_path(uri) or uri


def _position(span_line: int, span_column: int, codec: PositionCodec, lines) -> T.Position:
    return codec.position_to_client_units(lines, ServerTextPosition(span_line - 1, span_column - 1))


def span_range(span: Span, codec: PositionCodec, lines) -> T.Range:
    """An LSP range (client units) of a span (1-based lines, character columns)."""
    return T.Range(_position(span.line, span.column, codec, lines), _position(span.end_line, span.end_column, codec, lines))


def to_lsp_diagnostic(d: Diagnostic, uri: str, codec: PositionCodec, lines) -> T.Diagnostic:
    """One armscript diagnostic as LSP: its span, code, severity, label and help in the message,
    and the spans it points to as related information."""
    span = d.span
    where = span_range(span, codec, lines) if span is not None else T.Range(T.Position(0, 0), T.Position(0, 0))
    message = d.message + (f": {d.label}" if d.label else "")
    for note in d.notes:
        message += f"\nnote: {note}"
    if d.help:
        message += f"\nhelp: {d.help}"
    related = [T.DiagnosticRelatedInformation(
        T.Location(uri if span is None or s.file == span.file else _file_uri(s.file), span_range(s, codec, lines)),
        label or "here") for s, label in d.related]
    return T.Diagnostic(range=where, message=message, severity=T.DiagnosticSeverity.Error if d.severity is Severity.ERROR
                        else T.DiagnosticSeverity.Warning, code=d.code, source=SOURCE,
                        related_information=related or None,
                        data={"replacement": d.replacement} if d.replacement else None)


def _file_uri(path: str) -> str:
    from pygls.uris import from_fs_path

    return from_fs_path(path) or path


def _guarded(server: ArmLanguageServer):
    """``server.feature``, with a handler that fails answered as "nothing here" (null) and told
    in one line in the editor's log, not as the server's traceback in the reply."""
    register_feature = server.feature

    def feature(name, options=None):
        def register(handler):
            @functools.wraps(handler)
            def answer(ls, params):
                try:
                    return handler(ls, params)
                except JsonRpcException:
                    raise  # an answer of the protocol's own (a rename that is refused)
                except Exception as exc:  # noqa: BLE001 - the last line of defence of a long-lived server
                    ls.window_log_message(T.LogMessageParams(
                        type=T.MessageType.Error,
                        message=f"armscript: {name} failed ({type(exc).__name__}: {exc}); this is a bug in "
                                "armscript, please report it"))
                    return None
            return register_feature(name, options)(answer) if options is not None else register_feature(name)(answer)
        return register
    return feature


class _NotAFailure(logging.Filter):
    """Leaves out of pygls's log a request answered with a protocol error of our own (a rename
    refused, with its reason): the client has the answer; a traceback on stderr is noise."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.exc_info and isinstance(record.exc_info[1], JsonRpcException))


def build_server() -> ArmLanguageServer:
    """The server with every feature registered (not started)."""
    rpc_log = logging.getLogger("pygls.protocol.json_rpc")
    if not any(isinstance(f, _NotAFailure) for f in rpc_log.filters):
        rpc_log.addFilter(_NotAFailure())
    ls = ArmLanguageServer()
    ls.feature = _guarded(ls)

    @ls.feature(T.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls: ArmLanguageServer, params: T.DidOpenTextDocumentParams):
        ls.check_now(params.text_document.uri)

    @ls.feature(T.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls: ArmLanguageServer, params: T.DidChangeTextDocumentParams):
        ls.check_later(params.text_document.uri)

    @ls.feature(T.TEXT_DOCUMENT_DID_SAVE)
    def did_save(ls: ArmLanguageServer, params: T.DidSaveTextDocumentParams):
        ls.check_now(params.text_document.uri)  # a profile beside it may have changed too

    @ls.feature(T.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls: ArmLanguageServer, params: T.DidCloseTextDocumentParams):
        state = ls.documents.pop(params.text_document.uri, None)
        if state is not None and state.timer is not None:
            state.timer.cancel()
        ls.text_document_publish_diagnostics(T.PublishDiagnosticsParams(uri=params.text_document.uri, diagnostics=[]))

    @ls.feature(T.TEXT_DOCUMENT_HOVER)
    def hover(ls: ArmLanguageServer, params: T.HoverParams):
        an = ls.analysis_for(params.text_document.uri)
        h = F.hover_at(an, ls.offset_of(an, params.position))
        if h is None:
            return None
        return T.Hover(contents=T.MarkupContent(kind=T.MarkupKind.Markdown, value=h.markdown),
                       range=ls.range_of(an, h.span))

    @ls.feature(T.TEXT_DOCUMENT_COMPLETION, T.CompletionOptions(trigger_characters=[" ", "("]))
    def completion(ls: ArmLanguageServer, params: T.CompletionParams):
        an = ls.analysis_for(params.text_document.uri, full=False)
        items = [T.CompletionItem(label=c.label, kind=COMPLETION_KINDS.get(c.kind), detail=c.detail or None,
                                  insert_text=c.insert)
                 for c in F.completions_at(an, ls.offset_of(an, params.position))]
        return T.CompletionList(is_incomplete=False, items=items)

    @ls.feature(T.TEXT_DOCUMENT_DEFINITION)
    def definition(ls: ArmLanguageServer, params: T.DefinitionParams):
        an = ls.analysis_for(params.text_document.uri)
        span = F.definition_at(an, ls.offset_of(an, params.position))
        return T.Location(params.text_document.uri, ls.range_of(an, span)) if span else None

    @ls.feature(T.TEXT_DOCUMENT_REFERENCES)
    def references(ls: ArmLanguageServer, params: T.ReferenceParams):
        an = ls.analysis_for(params.text_document.uri)
        spans = F.references_at(an, ls.offset_of(an, params.position), params.context.include_declaration)
        return [T.Location(params.text_document.uri, ls.range_of(an, s)) for s in spans]

    @ls.feature(T.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    def symbols(ls: ArmLanguageServer, params: T.DocumentSymbolParams):
        an = ls.analysis_for(params.text_document.uri)

        def convert(s: F.Symbol) -> T.DocumentSymbol:
            return T.DocumentSymbol(name=s.name, kind=SYMBOL_KINDS[s.kind], range=ls.range_of(an, s.span),
                                    selection_range=ls.range_of(an, s.selection), detail=s.detail or None,
                                    children=[convert(c) for c in s.children] or None)

        return [convert(s) for s in F.document_symbols(an)]

    @ls.feature(T.TEXT_DOCUMENT_CODE_ACTION, T.CodeActionOptions(
        code_action_kinds=[T.CodeActionKind.QuickFix, T.CodeActionKind.SourceFixAll]))
    def code_actions(ls: ArmLanguageServer, params: T.CodeActionParams):
        """Quick fixes at the range; with `source` or `source.fixAll` asked for (the editor's source
        actions, a fix on save), every fix of the document at once (``features.fix_all``)."""
        uri = params.text_document.uri
        an = ls.analysis_for(uri)
        codec, lines = ls.workspace.position_codec, an.text.splitlines(True)

        def edit(edits) -> T.WorkspaceEdit:
            return T.WorkspaceEdit(changes={uri: [T.TextEdit(ls.range_of(an, span), text) for span, text in edits]})

        # the kinds asked for ("source" asks for every source action, "source.fixAll" among them)
        kinds = None if not params.context.only else {str(getattr(k, "value", k)) for k in params.context.only}
        if kinds is not None and any(k and "source.fixAll".startswith(k) for k in kinds):
            fixed = F.fix_all(an)
            return [] if fixed is None else [T.CodeAction(
                title=fixed[0], kind=T.CodeActionKind.SourceFixAll, edit=edit(fixed[1]),
                diagnostics=[to_lsp_diagnostic(d, uri, codec, lines) for d in fixed[2]])]
        if kinds is not None and "quickfix" not in kinds:
            return []
        start, end = ls.offset_of(an, params.range.start), ls.offset_of(an, params.range.end)
        return [T.CodeAction(title=f.title, kind=T.CodeActionKind.QuickFix, is_preferred=True,
                             diagnostics=[to_lsp_diagnostic(f.diagnostic, uri, codec, lines)], edit=edit(f.edits))
                for f in F.fixes_in(an, start, end)]

    @ls.feature(T.TEXT_DOCUMENT_PREPARE_RENAME)
    def prepare_rename(ls: ArmLanguageServer, params: T.PrepareRenameParams):
        an = ls.analysis_for(params.text_document.uri)
        span = F.rename_target(an, ls.offset_of(an, params.position))
        return ls.range_of(an, span) if span is not None else None

    @ls.feature(T.TEXT_DOCUMENT_RENAME, T.RenameOptions(prepare_provider=True))
    def rename(ls: ArmLanguageServer, params: T.RenameParams):
        uri = params.text_document.uri
        an = ls.analysis_for(uri)
        try:
            spans = F.rename_edits(an, ls.offset_of(an, params.position), params.new_name)
        except F.RenameError as exc:
            raise JsonRpcInvalidParams(str(exc)) from None
        return T.WorkspaceEdit(changes={uri: [T.TextEdit(ls.range_of(an, s), params.new_name) for s in spans]})

    @ls.feature(T.TEXT_DOCUMENT_SIGNATURE_HELP, T.SignatureHelpOptions(trigger_characters=["(", ","]))
    def signature_help(ls: ArmLanguageServer, params: T.SignatureHelpParams):
        an = ls.analysis_for(params.text_document.uri, full=False)
        sig = F.signature_at(an, ls.offset_of(an, params.position))
        if sig is None:
            return None
        info = T.SignatureInformation(label=sig.label, documentation=sig.doc or None,
                                      parameters=[T.ParameterInformation(label=p) for p in sig.params])
        return T.SignatureHelp(signatures=[info], active_signature=0, active_parameter=sig.active)

    @ls.feature(T.TEXT_DOCUMENT_INLAY_HINT)
    def inlay_hints(ls: ArmLanguageServer, params: T.InlayHintParams):
        an = ls.analysis_for(params.text_document.uri)
        start, end = ls.offset_of(an, params.range.start), ls.offset_of(an, params.range.end)
        codec, lines = ls.workspace.position_codec, an.text.splitlines(True)
        hints = []
        for offset, label in F.inlay_hints(an, start, end):
            line, col = an.source.position(offset)
            hints.append(T.InlayHint(position=_position(line, col, codec, lines), label=label,
                                     kind=T.InlayHintKind.Type, padding_left=True,
                                     tooltip="the time the plan gives this command (arm check --explain)"))
        return hints

    @ls.feature(T.TEXT_DOCUMENT_FORMATTING)
    def formatting(ls: ArmLanguageServer, params: T.DocumentFormattingParams):
        an = ls.analysis_for(params.text_document.uri, full=False)
        new = F.formatted(an)
        if new is None or new == an.text:
            return []
        lines = an.text.splitlines(True)
        end = T.Position(len(lines), 0)
        return [T.TextEdit(range=T.Range(T.Position(0, 0), end), new_text=new)]

    return ls


def serve() -> None:
    """Run the server on stdin/stdout until the client ends it."""
    build_server().start_io()
