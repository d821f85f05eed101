"""A small HTTP proxy in front of a real OpenAI-compatible server, for the endpoint tests: it
counts the chat requests that reach the server, the most in flight at once and the API keys
sent, and can answer the first N chat requests with 503 (``Retry-After: 0``) or every request
with 401 (echoing the key, as hosted APIs echo part of it)."""

from __future__ import annotations

import threading
import urllib.error
import urllib.request
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from types import TracebackType
from typing import Any, Self


class CountingProxy:
    """``with CountingProxy(upstream) as p: ... p.base_url``."""

    def __init__(self, upstream: str) -> None:
        self.upstream = upstream.rstrip("/")
        self.chat_requests = 0
        """Chat requests that reached the upstream server."""
        self.failed_on_purpose = 0
        self.fail_next = 0
        """Answer this many chat requests with 503 before forwarding again."""
        self.refuse_key = False
        """Answer everything with 401, echoing the Authorization header."""
        self.in_flight = 0
        self.max_in_flight = 0
        self.keys_seen: set[str] = set()
        self._lock = threading.Lock()
        proxy = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:
                return None

            def _relay(self, method: str) -> None:
                body = self.rfile.read(int(self.headers.get("Content-Length") or 0))
                auth = self.headers.get("Authorization", "")
                with proxy._lock:
                    proxy.keys_seen.add(auth)
                if proxy.refuse_key:
                    return self._answer(401, b'{"error": {"message": "Incorrect API key '
                                        b'provided: ' + auth.encode() + b'"}}')
                chat = self.path.endswith("/chat/completions")
                if chat:
                    with proxy._lock:
                        if proxy.fail_next > 0:
                            proxy.fail_next -= 1
                            proxy.failed_on_purpose += 1
                            fail = True
                        else:
                            fail = False
                            proxy.chat_requests += 1
                            proxy.in_flight += 1
                            proxy.max_in_flight = max(proxy.max_in_flight, proxy.in_flight)
                    if fail:
                        return self._answer(503, b'{"error": "busy"}', {"Retry-After": "0"})
                try:
                    req = urllib.request.Request(
                        proxy.upstream + self.path.removeprefix("/v1"), data=body or None,
                        method=method, headers={"Content-Type": "application/json"})
                    try:
                        with urllib.request.urlopen(req, timeout=300) as resp:
                            self._answer(resp.status, resp.read())
                    except urllib.error.HTTPError as exc:
                        self._answer(exc.code, exc.read())
                finally:
                    if chat:
                        with proxy._lock:
                            proxy.in_flight -= 1

            def _answer(self, status: int, payload: bytes,
                        headers: dict[str, str] | None = None) -> None:
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(payload)))
                for k, v in (headers or {}).items():
                    self.send_header(k, v)
                self.end_headers()
                self.wfile.write(payload)

            def do_GET(self) -> None:
                self._relay("GET")

            def do_POST(self) -> None:
                self._relay("POST")

        self._server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self.base_url = f"http://127.0.0.1:{self._server.server_address[1]}/v1"
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)

    def __enter__(self) -> Self:
        self._thread.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._server.shutdown()
        self._server.server_close()
