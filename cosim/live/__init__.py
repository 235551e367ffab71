"""Watching and steering a run while it runs: the log's channels live over the Foxglove WebSocket protocol.

* ``session``: :class:`LiveSession`, where a run is served; the recorder's second consumer;
* ``server``: the server itself (foxglove-sdk's), fed with what the log is fed, thinned for the viewer;
* ``pacing``: wall-clock pacing, an observer that only waits;
* ``input``: what a viewer sends (a new goal, a tunable parameter), taken into the run between steps;
* ``replay``: a recorded log streamed the same way.

docs/foxglove.md ("Watch a run live") says how to use it.
"""
from cosim.live.session import LiveSession

__all__ = ["LiveSession"]
