"""Run a command under a memory checker and print what it found as JSON (marl_land.bench.memcheck).

python benchmarks/memcheck.py malloc-check -- marl-land bench soak --mode perception --frames-dir DIR
python benchmarks/memcheck.py valgrind --log-dir /tmp/vg -- marl-land bench soak --mode perception ...
python benchmarks/memcheck.py race -- python benchmarks/render_loop.py 300
"""

import sys

from marl_land.bench.memcheck import main

if __name__ == "__main__":
    sys.exit(main())
