"""Print the `detector` benchmark's figures as JSON (same as `marl-land bench detector --json`)."""

import json
import sys

from marl_land.bench import detector

if __name__ == "__main__":
    frames = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    print(json.dumps(detector.run(frames=frames), indent=2))
