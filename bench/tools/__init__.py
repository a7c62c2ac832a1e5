"""Measurement scripts behind the figures in docs/ (moved out of the production packages, issue 24).

Each is ``python -m bench.tools.<name>`` and prints what the docs quote; docs/architecture.md lists them.
"""
