"""The live view: a run's messages served to Foxglove over its WebSocket protocol
(``foxglove.websocket.v1``) while it runs, on the same topics and schemas as the log.

foxglove-sdk's server does the protocol; this module advertises one channel per topic of
:func:`snakeform.log.topics.run_topics`, with the schema and encoding the log stores (JSON, or
protobuf for the scans), and logs each
tick's messages on them stamped with simulated time. Each view has its own SDK context, so
two views (or a view and the SDK's global context) do not share channels.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from snakeform.errors import InputError
from snakeform.log.format import encode_payload
from snakeform.log.schemas.catalogue import (
    encodings,
    has_top_level_timestamp,
    payload_encoder,
    schema_bytes,
)
from snakeform.log.schemas.payloads import stamp
from snakeform.log.topics import run_topics

DEFAULT_PORT = 8765


class LiveView:
    """A Foxglove WebSocket server for one run of ``n_robots`` robots on ``host``:``port``
    (port 0: any free port; :attr:`port` says which), with the log's channels (``scans``:
    with the scans' channels, as a log whose scan rate is not 0). InputError (flag
    ``--port``) when the port cannot be bound."""

    def __init__(
        self, n_robots: int, port: int = DEFAULT_PORT, host: str = "127.0.0.1", scans: bool = True
    ):
        import foxglove

        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name="snakeform", host=host, port=port, context=self._context
            )
        except RuntimeError as exc:
            raise InputError("--port", str(port), f"cannot serve on it ({exc})") from None
        self._channels: dict[str, Any] = {}
        self._stamped: dict[str, bool] = {}
        self._encoders: dict[str, Any] = {}
        for topic, schema in run_topics(n_robots, scans):
            message_encoding, schema_encoding = encodings(schema)
            self._channels[topic] = foxglove.Channel(
                topic,
                schema=foxglove.Schema(
                    name=schema, encoding=schema_encoding, data=schema_bytes(schema)
                ),
                message_encoding=message_encoding,
                context=self._context,
            )
            self._stamped[topic] = has_top_level_timestamp(schema)
            self._encoders[topic] = payload_encoder(schema) or encode_payload

    @property
    def port(self) -> int:
        return self._server.port

    def publish(self, t_ns: int, messages: Iterable[tuple[str, Mapping[str, Any] | bytes]]) -> None:
        """Send one tick's (topic, payload) messages at simulated time t_ns (ns): bytes as the
        log stores them, or a payload the log would stamp with that time."""
        ts = None
        for topic, payload in messages:
            if not isinstance(payload, bytes):
                if self._stamped[topic] and "timestamp" not in payload:
                    ts = ts or stamp(t_ns)
                    payload = {"timestamp": ts, **payload}
                payload = self._encoders[topic](payload)
            self._channels[topic].log(payload, log_time=t_ns)

    def close(self) -> None:
        """Unadvertise the channels and stop the server."""
        for channel in self._channels.values():
            channel.close()
        self._server.stop()
