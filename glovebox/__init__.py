"""The glovebox supervisor's command line (`glovebox`), `glovebox up`, and the harness tests and benchmarks share.

It stands on every other package; none imports it.
"""
