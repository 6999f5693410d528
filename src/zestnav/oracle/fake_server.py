"""A real HTTP server on 127.0.0.1 speaking the chat-completions protocol, scripted per call.

For tests and offline demos of the OpenAI-compatible backend: ``with FakeChatServer(default_text="[0.5]") as srv:``
then point ``oracle.base_url`` (or ``$OPENAI_BASE_URL``) at ``srv.base_url``. Each request pops the next
scripted :class:`Reply` (status, answer texts, delay, headers) or answers ``default_text``; every request
body and header set is recorded. It is not a model: it returns the scripted text, whatever the image.

From a shell (offline checks of ``zest label`` or any OpenAI client)::

    python -m zestnav.oracle.fake_server --text "[0.9, 0.5, 0.1]" --port 8089
    OPENAI_BASE_URL=http://127.0.0.1:8089/v1 zest label photo.png --max-regions 3
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

__all__ = ["FakeChatServer", "Reply"]


@dataclass
class Reply:
    """One scripted reply: HTTP status, choices' texts (None = use the default), delay, headers."""

    status: int = 200
    texts: list[str] | None = None
    delay_s: float = 0.0
    headers: dict[str, str] = field(default_factory=dict)
    body: Any = None  # raw JSON body overriding everything
    honour_n: bool = True


class FakeChatServer:
    """``with FakeChatServer(default_text=...) as srv: srv.base_url``; ``srv.script(Reply(...))``."""

    def __init__(self, default_text: str = "[0.5]", model: str = "fake-vlm-1", *, port: int = 0) -> None:
        self.default_text = default_text
        self.model = model
        self.replies: deque[Reply] = deque()
        self.requests: list[dict[str, Any]] = []
        self.headers: list[dict[str, str]] = []
        self._lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:  # keep test output clean
                pass

            def do_POST(self) -> None:  # noqa: N802 - http.server API
                length = int(self.headers.get("content-length", 0))
                body = json.loads(self.rfile.read(length) or b"{}")
                with server._lock:
                    server.requests.append({"path": self.path, "body": body})
                    server.headers.append({k.lower(): v for k, v in self.headers.items()})
                    reply = server.replies.popleft() if server.replies else Reply()
                if reply.delay_s:
                    time.sleep(reply.delay_s)
                if reply.status != 200:
                    payload = {"error": {"message": f"scripted error {reply.status}", "type": "server_error"}}
                else:
                    payload = reply.body if reply.body is not None else server._completion(body, reply)
                data = json.dumps(payload).encode()
                try:
                    self.send_response(reply.status)
                    self.send_header("content-type", "application/json")
                    self.send_header("content-length", str(len(data)))
                    for k, v in reply.headers.items():
                        self.send_header(k, v)
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):
                    pass

        self._httpd = ThreadingHTTPServer(("127.0.0.1", int(port)), Handler)
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, daemon=True)

    def _completion(self, body: dict[str, Any], reply: Reply) -> dict[str, Any]:
        n = int(body.get("n", 1)) if reply.honour_n else 1
        texts = reply.texts or [self.default_text]
        choices = [
            {"index": i, "message": {"role": "assistant", "content": texts[i % len(texts)]}, "finish_reason": "stop"}
            for i in range(n)
        ]
        return {
            "id": f"chatcmpl-{len(self.requests)}",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": self.model,
            "choices": choices,
            "usage": {"prompt_tokens": 321, "completion_tokens": 7 * n, "total_tokens": 321 + 7 * n},
        }

    def script(self, *replies: Reply) -> None:
        with self._lock:
            self.replies.extend(replies)

    @property
    def base_url(self) -> str:
        host, port = self._httpd.server_address[:2]
        return f"http://{host}:{port}/v1"

    def __enter__(self) -> FakeChatServer:
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()


def main(argv: list[str] | None = None) -> None:
    """Serve on 127.0.0.1 until interrupted; prints the base URL first (one line, flushed)."""
    ap = argparse.ArgumentParser(prog="python -m zestnav.oracle.fake_server", description=__doc__.splitlines()[0])
    ap.add_argument("--text", default="[0.5]", help="answer text of every completion")
    ap.add_argument("--model", default="fake-vlm-1", help="model name reported in the responses")
    ap.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (0: any free port)")
    args = ap.parse_args(argv)
    with FakeChatServer(default_text=args.text, model=args.model, port=args.port) as srv:
        print(srv.base_url, flush=True)
        try:
            threading.Event().wait()
        except KeyboardInterrupt:
            pass


if __name__ == "__main__":
    main()
