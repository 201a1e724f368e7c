"""``python -m benchmarks``: the whole benchmark suite (see :mod:`benchmarks.run_all`)."""

from benchmarks.run_all import main

main()
