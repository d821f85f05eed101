"""Benchmarks and fidelity harnesses (library side of ``vheval bench``)."""
