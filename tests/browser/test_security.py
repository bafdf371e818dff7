"""The server's request checks (the tetray-view crate doc, "HTTP"), with plain HTTP requests written byte by byte: a
missing token gets 401 and a wrong one 403 on every route, a foreign Host (DNS rebinding) gets 403, and a
WebSocket upgrade from a foreign Origin gets 403 while the page's own Origin gets 101."""

from __future__ import annotations

import base64
import os
import socket
from typing import Dict, Optional

import pytest

ROUTES = ["/", "/app.js", "/api/meta", "/api/state", "/api/screenshot?width=16&height=16", "/ws"]


def raw_status(port: int, path: str, headers: Dict[str, Optional[str]]) -> int:
    """Sends `GET path` with exactly these headers (None leaves one out) and returns the status code."""
    lines = [f"GET {path} HTTP/1.1"]
    lines += [f"{k}: {v}" for k, v in headers.items() if v is not None]
    request = ("\r\n".join(lines) + "\r\n\r\n").encode()
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall(request)
        reply = b""
        while b"\r\n" not in reply:
            chunk = s.recv(4096)
            if not chunk:
                break
            reply += chunk
    status_line = reply.split(b"\r\n", 1)[0].decode(errors="replace")
    parts = status_line.split()
    assert len(parts) >= 2 and parts[0].startswith("HTTP/1."), f"not an HTTP reply: {reply[:200]!r}"
    return int(parts[1])


def upgrade_headers(
    server, origin: Optional[str], host: Optional[str] = None, token: Optional[str] = "good"
) -> Dict[str, Optional[str]]:
    return {
        "Host": host or f"127.0.0.1:{server.port}",
        "Upgrade": "websocket",
        "Connection": "Upgrade",
        "Sec-WebSocket-Key": base64.b64encode(os.urandom(16)).decode(),
        "Sec-WebSocket-Version": "13",
        "Origin": origin,
        "Authorization": None if token is None else f"Bearer {server.token if token == 'good' else token}",
    }


@pytest.mark.parametrize("path", ROUTES)
def test_missing_token_is_401(default_server, path):
    headers = {"Host": f"127.0.0.1:{default_server.port}"}
    if path == "/ws":
        headers = upgrade_headers(default_server, f"http://127.0.0.1:{default_server.port}", token=None)
    assert raw_status(default_server.port, path, headers) == 401


@pytest.mark.parametrize("path", ROUTES)
@pytest.mark.parametrize("how", ["query", "bearer", "cookie"])
def test_wrong_token_is_403(default_server, path, how):
    wrong = "0" * len(default_server.token)
    headers: Dict[str, Optional[str]] = {"Host": f"127.0.0.1:{default_server.port}"}
    if path == "/ws":
        headers = upgrade_headers(default_server, f"http://127.0.0.1:{default_server.port}", token=None)
    target = path
    if how == "query":
        target += ("&" if "?" in path else "?") + f"token={wrong}"
    elif how == "bearer":
        headers["Authorization"] = f"Bearer {wrong}"
    else:
        headers["Cookie"] = f"tetray_token_{default_server.port}={wrong}"
    assert raw_status(default_server.port, target, headers) == 403


@pytest.mark.parametrize("how", ["query", "bearer", "cookie"])
def test_right_token_is_200(default_server, how):
    headers: Dict[str, Optional[str]] = {"Host": f"127.0.0.1:{default_server.port}"}
    target = "/api/meta"
    if how == "query":
        target += f"?token={default_server.token}"
    elif how == "bearer":
        headers["Authorization"] = f"Bearer {default_server.token}"
    else:
        headers["Cookie"] = f"tetray_token_{default_server.port}={default_server.token}"
    assert raw_status(default_server.port, target, headers) == 200


def test_urllib_without_token(default_server):
    """The same through an ordinary client: no token 401, a wrong one 403."""
    import urllib.error
    import urllib.request

    for url, code in [
        (default_server.base + "/api/meta", 401),
        (default_server.base + "/?token=" + "x" * 32, 403),
        (default_server.base + "/api/state?token=" + default_server.token[:-1], 403),
    ]:
        with pytest.raises(urllib.error.HTTPError) as error:
            urllib.request.urlopen(url, timeout=30)
        assert error.value.code == code, url


@pytest.mark.parametrize(
    "host", ["evil.example:{port}", "evil.example", "127.0.0.1:{other}", "127.0.0.2:{port}", "localhost.evil.example:{port}"]
)
def test_bad_host_is_403(default_server, host):
    """DNS rebinding: the token is right, but the Host names another server."""
    port = default_server.port
    headers = {"Host": host.format(port=port, other=port + 1), "Authorization": f"Bearer {default_server.token}"}
    assert raw_status(port, "/api/meta", headers) == 403
    assert (
        raw_status(
            port, "/ws", upgrade_headers(default_server, f"http://127.0.0.1:{port}", host=host.format(port=port, other=port + 1))
        )
        == 403
    )


@pytest.mark.parametrize("host", ["127.0.0.1:{port}", "localhost:{port}", "LOCALHOST:{port}"])
def test_own_host_is_accepted(default_server, host):
    headers = {"Host": host.format(port=default_server.port), "Authorization": f"Bearer {default_server.token}"}
    assert raw_status(default_server.port, "/api/meta", headers) == 200


@pytest.mark.parametrize(
    "origin",
    [
        "http://evil.example",
        "http://evil.example:{port}",
        "null",
        "https://127.0.0.1:{port}",
        "http://127.0.0.1:{other}",
        "http://127.0.0.1",
        "file://",
    ],
)
def test_foreign_origin_websocket_is_403(default_server, origin):
    port = default_server.port
    o = origin.format(port=port, other=port + 1)
    assert raw_status(port, "/ws", upgrade_headers(default_server, o)) == 403
    # and the same Origin on an API request
    assert (
        raw_status(
            port, "/api/state", {"Host": f"127.0.0.1:{port}", "Origin": o, "Authorization": f"Bearer {default_server.token}"}
        )
        == 403
    )


@pytest.mark.parametrize("origin", ["http://127.0.0.1:{port}", "http://localhost:{port}"])
def test_own_origin_websocket_upgrades(default_server, origin):
    port = default_server.port
    assert raw_status(port, "/ws", upgrade_headers(default_server, origin.format(port=port))) == 101


def test_cookie_from_page_load(default_server):
    """GET /?token=T sets the HttpOnly, SameSite=Strict cookie the page's modules and socket then use."""
    import urllib.request

    with urllib.request.urlopen(default_server.url, timeout=30) as response:
        cookies = response.headers.get_all("Set-Cookie")
    assert cookies, "no Set-Cookie on the page load"
    cookie = cookies[0]
    assert cookie.startswith(f"tetray_token_{default_server.port}={default_server.token}"), cookie
    attributes = {a.strip().lower() for a in cookie.split(";")[1:]}
    assert "httponly" in attributes and "samesite=strict" in attributes, cookie
