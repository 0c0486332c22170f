"""A Prometheus endpoint for the daemon's health (``[metrics] listen``; the extra ``robotd[metrics]``).

prometheus-client serves ``/metrics`` from its own thread with its own registry (not the process-wide
default, so tests and a host application can run several). The loop hands over each cycle's state
(:meth:`Metrics.observe`: the lateness goes into a histogram, the rest is kept); everything else is read
from that last state when Prometheus scrapes, so a scrape costs the loop nothing:

- ``robotd_loop_lateness_seconds`` (histogram), ``robotd_loop_overruns_total``, ``robotd_loop_rate_hz``;
- ``robotd_place_cells``, ``robotd_transitions``, ``robotd_links``;
- ``robotd_base_<counter>_total``: the base's counters (on a robot its link's timeouts, corrupt lines,
  retries, reconnects, ...; on the simulator the commands it took);
- ``robotd_base_ok``, and ``robotd_component_level{component=...}``: the diagnostics levels
  (0 OK, 1 WARN, 2 ERROR, 3 STALE, as ROS's diagnostic_msgs).
"""

from __future__ import annotations

import threading
from typing import Any

from .errors import UsageError

LEVELS = {"OK": 0, "WARN": 1, "ERROR": 2, "STALE": 3}
LATENESS_BUCKETS = (0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


class Metrics:
    def __init__(self, host: str, port: int, name: str = "robot") -> None:
        try:
            from prometheus_client import CollectorRegistry, Histogram
        except ImportError:
            raise UsageError("[metrics] listen needs prometheus-client: pip install 'robotd[metrics]'") from None
        self.host, self.port, self.name = host, port, name
        self.registry = CollectorRegistry()
        self.lateness = Histogram("robotd_loop_lateness_seconds", "How late each cycle started (seconds)",
                                  buckets=LATENESS_BUCKETS, registry=self.registry)
        self._state: dict | None = None
        self._lock = threading.Lock()
        self.registry.register(_StateCollector(self))
        self._server: Any = None  # the WSGI server prometheus-client started

    def start(self) -> str:
        from prometheus_client import start_http_server

        try:
            self._server, _ = start_http_server(self.port, addr=self.host, registry=self.registry)
        except OSError as e:
            raise UsageError(f"[metrics] listen = {self.host}:{self.port}: cannot listen ({e.strerror})") from None
        return f"http://{self.host}:{self.port}/metrics"

    def observe(self, state: dict) -> None:
        """One cycle's state (the JSON the loop publishes)."""
        self.lateness.observe(max(0.0, float(state["loop"]["lateness"])))
        with self._lock:
            self._state = state

    def last(self) -> dict | None:
        with self._lock:
            return self._state

    def close(self) -> None:
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None


class _StateCollector:
    """Reads the last state at scrape time."""

    def __init__(self, metrics: Metrics) -> None:
        self.metrics = metrics

    def collect(self):
        from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

        st = self.metrics.last()
        if st is None:
            return
        loop = st["loop"]
        yield CounterMetricFamily("robotd_loop_overruns", "Cycles that ended after the next deadline",
                                  value=loop["overruns"])
        yield GaugeMetricFamily("robotd_loop_rate_hz", "Cycles per second over the last cycles", value=loop["rate_hz"])
        for key, doc in (("place_cells", "Place cells learned"), ("transitions", "Transition cells learned"),
                         ("links", "Links of the cognitive map")):
            yield GaugeMetricFamily(f"robotd_{key}", doc, value=st[key])
        yield GaugeMetricFamily("robotd_base_ok", "1 while the base link works", value=1 if st["base"]["ok"] else 0)
        for key, value in sorted(st["base"].get("counters", {}).items()):
            yield CounterMetricFamily(f"robotd_base_{key}", f"The base's {key.replace('_', ' ')} counter", value=value)
        levels = GaugeMetricFamily("robotd_component_level", "Diagnostics level: 0 OK, 1 WARN, 2 ERROR, 3 STALE",
                                   labels=["component"])
        for comp, d in sorted((st.get("diagnostics") or {}).items()):
            levels.add_metric([comp], LEVELS[d["level"]])
        yield levels
