"""A Jupyter server's kernel driven over its REST and websocket API, with a user's token.

Used by tests/test_hub.py (each student's own server) and benchmarks/bench_hub_sizing.py.
"""

import asyncio
import json
import time
import urllib.request
import uuid
from pathlib import Path

import tornado.httpclient
import tornado.websocket


def request(url, token, method="GET", body=None, timeout=60):
    """One JSON call to a Jupyter/JupyterHub REST API with a token (None for an empty reply)."""
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(url, data=data, method=method,
                                 headers={"Authorization": f"token {token}",
                                          "Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=timeout) as r:
        text = r.read().decode()
        return json.loads(text) if text.strip() else None


class Kernel:
    """A kernel of one student's server, driven through its websocket with that student's token."""

    def __init__(self, server: str, token: str, path: str):
        self.server, self.token = server, token
        # A session for the notebook, as JupyterLab opens one: the kernel starts in its folder.
        session = request(f"{server}/api/sessions", token, "POST",
                          {"path": path, "type": "notebook", "name": Path(path).name,
                           "kernel": {"name": "python3"}})
        self.id, self.session = session["kernel"]["id"], session["id"]

    def run(self, code: str, timeout=90) -> dict:
        async def go():
            url = (self.server.replace("http", "ws", 1) + f"/api/kernels/{self.id}/channels")
            ws = await tornado.websocket.websocket_connect(tornado.httpclient.HTTPRequest(
                url, headers={"Authorization": f"token {self.token}"}))
            msg_id = uuid.uuid4().hex
            ws.write_message(json.dumps({
                "header": {"msg_id": msg_id, "msg_type": "execute_request", "username": "",
                           "session": uuid.uuid4().hex, "version": "5.3"},
                "parent_header": {}, "metadata": {}, "channel": "shell",
                "content": {"code": code, "silent": False, "store_history": False,
                            "user_expressions": {}, "allow_stdin": False}}))
            result, idle = {"status": None, "ename": None, "stdout": ""}, False
            deadline = time.time() + timeout
            while time.time() < deadline:
                raw = await asyncio.wait_for(ws.read_message(), timeout)
                msg = json.loads(raw)
                if msg.get("parent_header", {}).get("msg_id") != msg_id:
                    continue
                kind = msg["msg_type"]
                if kind == "stream":
                    result["stdout"] += msg["content"]["text"]
                elif kind == "error":
                    result["ename"] = msg["content"]["ename"]
                elif kind == "execute_reply":
                    result["status"] = msg["content"]["status"]
                    result["ename"] = result["ename"] or msg["content"].get("ename")
                elif kind == "status" and msg["content"]["execution_state"] == "idle":
                    idle = True
                if result["status"] and idle:  # the reply and every output (iopub) are in
                    break
            ws.close()
            return result

        return asyncio.run(go())

    def shutdown(self):
        request(f"{self.server}/api/sessions/{self.session}", self.token, "DELETE")
