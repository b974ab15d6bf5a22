// The armscript extension: the .arm language (grammar, brackets, comments) and a client that
// starts `arm lsp` (the language server) for every .arm file. The command is the setting
// `armscript.server.command` (default: `arm`, found on PATH; give the full path of the arm in
// your virtual environment, e.g. /home/me/armscript/.venv/bin/arm).
const vscode = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const config = vscode.workspace.getConfiguration("armscript");
  const command = config.get("server.command") || "arm";
  const serverOptions = { command, args: ["lsp"], transport: TransportKind.stdio };
  const clientOptions = {
    documentSelector: [{ scheme: "file", language: "armscript" }, { scheme: "untitled", language: "armscript" }],
    synchronize: { fileEvents: vscode.workspace.createFileSystemWatcher("**/*.toml") },
  };
  client = new LanguageClient("armscript", "armscript language server", serverOptions, clientOptions);
  context.subscriptions.push({ dispose: () => client && client.stop() });
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
