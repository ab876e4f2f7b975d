"""Print the `control` benchmark's figures as JSON (same as `marl-land bench control --json`)."""

import json
import sys

from marl_land.bench import control

if __name__ == "__main__":
    world = sys.argv[1] if len(sys.argv) > 1 else "paper_lab"
    print(json.dumps(control.run(world), indent=2))
