"""A small Language Server Protocol client for the tests: it starts ``arm lsp`` as a process and
speaks JSON-RPC to it over its stdin and stdout (Content-Length framing), as an editor does."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
from pathlib import Path

REPLY_TIMEOUT_S = 60.0  # generous: a loaded machine may deschedule the server for a while


class LspClient:
    def __init__(self, root: Path):
        arm = Path(sys.executable).with_name("arm")
        self.proc = subprocess.Popen([str(arm), "lsp"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.messages: queue.Queue = queue.Queue()
        self.notifications: list[dict] = []
        self._next_id = 0
        threading.Thread(target=self._read, daemon=True).start()
        self.root = root
        self.capabilities = self.request("initialize", {"processId": os.getpid(), "rootUri": root.as_uri(),
                                                        "capabilities": {}})["capabilities"]
        self.notify("initialized", {})

    def _read(self) -> None:
        out = self.proc.stdout
        while True:
            headers = {}
            while True:
                line = out.readline()
                if not line:
                    return
                line = line.decode("ascii").strip()
                if not line:
                    break
                key, _, value = line.partition(":")
                headers[key.lower()] = value.strip()
            body = out.read(int(headers["content-length"]))
            self.messages.put(json.loads(body))

    def _send(self, message: dict) -> None:
        body = json.dumps({"jsonrpc": "2.0", **message}).encode("utf-8")
        self.proc.stdin.write(f"Content-Length: {len(body)}\r\n\r\n".encode("ascii") + body)
        self.proc.stdin.flush()

    def notify(self, method: str, params: dict) -> None:
        self._send({"method": method, "params": params})

    def request(self, method: str, params: dict):
        """Send a request and wait for its reply (notifications that come first are kept)."""
        self._next_id += 1
        rid = self._next_id
        self._send({"id": rid, "method": method, "params": params})
        while True:
            msg = self._take()
            if msg.get("id") == rid and "method" not in msg:
                if "error" in msg:
                    raise AssertionError(f"{method} failed: {msg['error']}")
                return msg.get("result")
            self._keep(msg)

    def _take(self) -> dict:
        try:
            return self.messages.get(timeout=REPLY_TIMEOUT_S)
        except queue.Empty:
            raise AssertionError("the language server did not answer; its stderr: "
                                 + (self.proc.stderr.read1(65536).decode(errors="replace") if self.proc.poll() is not None
                                    else "(still running)")) from None

    def _keep(self, msg: dict) -> None:
        if "id" in msg and "method" in msg:  # a request from the server (e.g. capabilities): say ok
            self._send({"id": msg["id"], "result": None})
        else:
            self.notifications.append(msg)

    def diagnostics(self, uri: str, version: int | None = None) -> list[dict]:
        """The next diagnostics published for ``uri`` (for ``version``, when given)."""
        for i, n in enumerate(self.notifications):
            if n.get("method") == "textDocument/publishDiagnostics" and n["params"]["uri"] == uri and \
                    (version is None or n["params"].get("version") == version):
                del self.notifications[: i + 1]
                return n["params"]["diagnostics"]
        while True:
            msg = self._take()
            if msg.get("method") == "textDocument/publishDiagnostics" and msg["params"]["uri"] == uri and \
                    (version is None or msg["params"].get("version") == version):
                return msg["params"]["diagnostics"]
            if "id" in msg and "method" in msg:
                self._keep(msg)

    def open(self, path: Path, text: str, version: int = 1) -> str:
        uri = path.as_uri()
        self.notify("textDocument/didOpen", {"textDocument": {"uri": uri, "languageId": "armscript",
                                                              "version": version, "text": text}})
        return uri

    def close(self) -> None:
        try:
            self.request("shutdown", {})
            self.notify("exit", {})
            self.proc.wait(timeout=REPLY_TIMEOUT_S)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            for stream in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
                stream.close()
