"""The Foxglove live view: a WebSocket client on 127.0.0.1 receives the advertised channels of
a running station, then trace (force), record and log messages that decode with their
schemas; the shipped layout is valid JSON and names only topics that exist."""
from __future__ import annotations

import asyncio
import json
import re
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from protocols.mcaplog.reader import read_json_messages
from protocols.site_config import REPO_ROOT, load_site_config
from protocols.zenoh_session import free_tcp_endpoint

websockets = pytest.importorskip("websockets")
LAYOUT = REPO_ROOT / "configs" / "foxglove" / "wim-live.json"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _conforms(msg: object, schema: dict) -> bool:
    """Enough of JSON-schema validation for these schemas: object, required keys, basic types."""
    if not isinstance(msg, dict) or any(k not in msg for k in schema.get("required", [])):
        return False
    kinds = {"number": (int, float), "integer": int, "string": str, "object": dict, "array": list, "boolean": bool}
    for key, prop in schema.get("properties", {}).items():
        t = prop.get("type")
        if key in msg and isinstance(t, str) and t in kinds and not isinstance(msg[key], kinds[t]):
            return False
    return True


async def _watch(port: int, hw_cmd: list[str], want: set[str]) -> tuple[dict[str, dict], dict[str, list]]:
    """Connect, subscribe to every advertised channel, start the emulator, collect messages."""
    # close_timeout: the station's Foxglove server does not answer the client's closing
    # handshake, and the client's default is to wait 10 s for it before it drops the connection
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                                  close_timeout=2) as ws:
        channels: dict[int, dict] = {}
        got: dict[str, list] = {}
        hw = None
        sub_id = 0
        end = time.monotonic() + 240
        try:
            while time.monotonic() < end and not want <= {t for t, v in got.items() if v}:
                try:
                    frame = await asyncio.wait_for(ws.recv(), 5)
                except TimeoutError:
                    frame = None
                except websockets.ConnectionClosed:
                    break                                # the station finished
                if isinstance(frame, str):
                    m = json.loads(frame)
                    if m.get("op") == "advertise":
                        subs = []
                        for c in m["channels"]:
                            channels[c["id"]] = c
                            subs.append({"id": (sub_id := sub_id + 1), "channelId": c["id"]})
                            c["sub"] = sub_id
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif isinstance(frame, bytes) and frame[0] == 1:
                    _, sid, _ = struct.unpack_from("<BIQ", frame)
                    ch = next(c for c in channels.values() if c.get("sub") == sid)
                    got.setdefault(ch["topic"], []).append(json.loads(frame[13:]))
                if hw is None and channels:
                    hw = subprocess.Popen(hw_cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        finally:
            if hw is not None:
                hw.wait(timeout=240)
        return {c["topic"]: c for c in channels.values()}, got


def test_live_view_serves_traces_records_and_log(tmp_path: Path) -> None:
    port, endpoint = _free_port(), free_tcp_endpoint()
    out = tmp_path / "live.mcap"
    st = subprocess.Popen([sys.executable, "-m", "wim", "station", "run", "--endpoint", endpoint, "--out", str(out),
                           "--ready", "--quiet", "--foxglove", str(port), "--idle-timeout", "30"],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert st.stdout is not None and st.stdout.readline().startswith("STATION READY")
        hw_cmd = [sys.executable, "-m", "wim", "hw", "run", "--endpoint", endpoint, "--duration", "10", "--fast"]
        trace = "/wim/force/1/L1-A-left"
        advertised, got = asyncio.run(_watch(port, hw_cmd, {trace, "/wim/vehicles", "/wim/log"}))
        st.wait(timeout=120)
    finally:
        if st.poll() is None:
            st.kill()
    assert st.returncode == 0
    for topic in (trace, "/wim/vehicles", "/wim/truth/vehicles", "/wim/diagnostics", "/wim/log", "/wim/health"):
        assert topic in advertised and advertised[topic]["encoding"] == "json"
    for topic in (trace, "/wim/vehicles", "/wim/log"):
        schema = json.loads(advertised[topic]["schema"])
        assert got[topic] and all(_conforms(m, schema) for m in got[topic]), topic
    forces = [m["force_n"] for m in got[trace]]
    assert max(forces) > 1000.0                      # wheels on the sensor: newtons, not counts
    assert all(m["unit"] == "N" for m in got[trace])
    assert got["/wim/vehicles"][0]["lane"] in (1, 2) and "flags" in got["/wim/vehicles"][0]
    # the log of that run holds the same traces, so the layout shows them for the file too
    msgs, _ = read_json_messages(out, [trace])
    assert msgs and all("force_n" in m for _, _, m in msgs)


def test_layout_is_valid_json_naming_topics_that_exist() -> None:
    layout = json.loads(LAYOUT.read_text())
    assert set(layout) >= {"configById", "layout"}
    site = load_site_config()
    exist = {"/wim/vehicles", "/wim/truth/vehicles", "/wim/diagnostics", "/wim/log", "/wim/health", "/wim/busload"}
    exist |= {f"/wim/force/{lane.index}/{s.id}" for lane in site.config.lanes for s in lane.sensors}
    named = set()
    for panel in layout["configById"].values():
        for key in ("topicPath", "topicToRender"):
            if key in panel:
                named.add(re.split(r"[.{\[]", panel[key], maxsplit=1)[0])
        for path in panel.get("paths", []):
            named.add(re.split(r"\.(?=[a-z_]+$)", path["value"])[0])
    assert named and named <= exist, named - exist
    panels_in_tree = set(re.findall(r'"([A-Za-z]+![A-Za-z0-9]+)"', json.dumps(layout["layout"])))
    assert panels_in_tree == set(layout["configById"])
    lanes = {lane.index for lane in site.config.lanes}
    assert {int(t.split("/")[3]) for t in named if t.startswith("/wim/force/")} == lanes
