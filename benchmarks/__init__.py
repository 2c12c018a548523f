"""Benchmarks of drake-grasp: ``python -m benchmarks`` (``make bench``) prints markdown tables
and writes ``out/bench/results.json``. Numbers are wall-clock times on the machine that runs
them; nothing here is asserted in the tests."""
