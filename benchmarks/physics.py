"""Print the `physics` benchmark's figures as JSON (same as `marl-land bench physics --json`)."""

import json
import sys

from marl_land.bench import physics

if __name__ == "__main__":
    world = sys.argv[1] if len(sys.argv) > 1 else "paper_lab"
    print(json.dumps(physics.run(world), indent=2))
