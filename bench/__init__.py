"""Benchmarks (quadgen.bench): chip cycles, simulator speed, the firmware's loop budget, the robustness report; the bench_*.py scripts run them."""
