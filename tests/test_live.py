"""snakeform run --live: a real WebSocket client against foxglove-sdk's server, while a run
runs. Every wait has a timeout, so a broken server fails the test instead of hanging it.

foxglove-sdk 0.30.3 names its subprotocol ``foxglove.sdk.v1``: the Foxglove WebSocket protocol
(``foxglove.websocket.v1``) under its new name, with the same messages. A client that offers
only the old name is refused; one that offers both gets the new one.
"""

from __future__ import annotations

import contextlib
import json
import struct
import threading
import time
from pathlib import Path

import jsonschema
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from snakeform.config import load_scenario
from snakeform.errors import InputError
from snakeform.log.live import LiveView
from snakeform.log.reader import iter_messages
from snakeform.log.topics import run_topics
from snakeform.sim import RunOptions, run

REPO = Path(__file__).resolve().parents[1]
PROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
TOPIC = "/robot_1/measurement"
TIMEOUT_S = 30


def _connect(port: int, protocols):
    return connect(
        f"ws://127.0.0.1:{port}", subprotocols=protocols, open_timeout=TIMEOUT_S, proxy=None
    )


def test_live_view_serves_the_logs_topics_and_messages(tmp_path):
    sc = load_scenario(
        REPO / "scenarios" / "paper_two_rooms.yaml",
        {
            "mode": "kinematic",
            "duration_s": 1.5,
            "formation.followers": 1,
            "sensors.lidar.beams": 91,
        },
    )
    log = tmp_path / "live.mcap"
    live = LiveView(2, port=0)
    runner = None
    try:
        assert live.port > 0
        with pytest.raises(InvalidStatus):
            _connect(live.port, PROTOCOLS[:1]).close()
        with _connect(live.port, PROTOCOLS) as ws:
            assert ws.subprotocol == "foxglove.sdk.v1"
            channels: dict[str, dict] = {}
            info = None
            while len(channels) < len(run_topics(2)):
                msg = json.loads(ws.recv(timeout=TIMEOUT_S))
                if msg["op"] == "serverInfo":
                    info = msg
                elif msg["op"] == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
            assert info is not None and info["name"] == "snakeform"
            assert {t: c["schemaName"] for t, c in channels.items()} == dict(run_topics(2))
            chan = channels[TOPIC]
            assert chan["encoding"] == "json" and chan["schemaEncoding"] == "jsonschema"
            scan = channels["/robot_1/scan"]
            assert (scan["encoding"], scan["schemaEncoding"]) == ("protobuf", "protobuf")
            ws.send(
                json.dumps(
                    {"op": "subscribe", "subscriptions": [{"id": 7, "channelId": chan["id"]}]}
                )
            )
            opts = RunOptions(out=log, tee=live.publish, realtime=True)
            runner = threading.Thread(target=run, args=(sc, opts), daemon=True)
            runner.start()
            while True:
                frame = ws.recv(timeout=TIMEOUT_S)
                if isinstance(frame, bytes):
                    break
        opcode, subscription, log_time = struct.unpack_from("<BIQ", frame)
        assert (opcode, subscription) == (1, 7)
        payload = json.loads(frame[13:])
        jsonschema.Draft202012Validator(json.loads(chan["schema"])).validate(payload)
    finally:
        if runner is not None:
            runner.join(timeout=TIMEOUT_S)
        live.close()
    assert runner is not None and not runner.is_alive()
    # The log is still written, and holds the very message the client got.
    logged = {m.log_time_ns: m.data for m in iter_messages(log, TOPIC)}
    assert len(logged) == 50 and logged[log_time] == payload
    assert payload["robot"] == "robot_1" and payload["dt"] == 0.03


def test_a_port_in_use_is_a_one_line_error():
    first = LiveView(1, port=0)
    try:
        with pytest.raises(InputError, match="--port") as err:
            LiveView(1, port=first.port)
        assert "\n" not in str(err.value)
    finally:
        first.close()


def test_a_run_without_scans_in_its_log_serves_no_scan_channel():
    """--live advertised every robot's /scan with --scan-rate 0, and sent nothing on them."""
    live = LiveView(2, port=0, scans=False)
    try:
        with _connect(live.port, PROTOCOLS) as ws:
            channels: set[str] = set()
            with contextlib.suppress(TimeoutError):
                while True:  # every advertisement the server makes at the connection
                    msg = json.loads(ws.recv(timeout=1.0))
                    if msg["op"] == "advertise":
                        channels |= {c["topic"] for c in msg["channels"]}
    finally:
        live.close()
    assert channels == {topic for topic, _ in run_topics(2, scans=False)}
    assert not any(topic.endswith("/scan") for topic in channels)


def test_realtime_holds_the_run_to_the_clock_up_to_its_last_tick(monkeypatch):
    """--realtime paced each tick against its start, every fifth tick: a run ended up to five
    ticks before the clock (0.3 s simulated in 0.2 s of wall time). On a clock that moves only
    while the run sleeps, the wall time is the simulated time."""
    import snakeform.sim.loop as loop

    class Clock:
        now = 0.0

        def perf_counter(self) -> float:
            return self.now

        def sleep(self, seconds: float) -> None:
            self.now += seconds

        def __getattr__(self, name: str):
            return getattr(time, name)

    monkeypatch.setattr(loop, "time", Clock())
    sc = load_scenario(
        REPO / "scenarios" / "paper_two_rooms.yaml", {"mode": "kinematic", "duration_s": 0.3}
    )
    result = run(sc, RunOptions(realtime=True))
    assert result.sim_s == pytest.approx(0.3) and result.wall_s == pytest.approx(0.3)
