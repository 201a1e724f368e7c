"""Speed and accuracy benchmarks of scara-pin (not tests: they print what they measure).

See ``benchmarks/README.md``.  ``python -m benchmarks`` runs them all.
"""
