"""The process harness: starts the nodes, probes them, runs picks and clutter rounds.

Used by scripts/demo.py, the benchmarks and the tests; no node imports it.
"""
