"""The live 3D view: what the daemon knows, streamed to Foxglove or Lichtblick (`avoidd[view]`).

`messages` and `composer` are sans-I/O and need no extra; only `publisher`, the I/O edge,
imports foxglove-sdk, and the daemon imports it only when `view.enabled` is true.
"""
