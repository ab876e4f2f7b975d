"""Print the `render` benchmark's figures as JSON (same as `marl-land bench render --json`)."""

import json
import sys

from marl_land.bench import render

if __name__ == "__main__":
    world = sys.argv[1] if len(sys.argv) > 1 else "paper_lab"
    print(json.dumps(render.run(world), indent=2))
