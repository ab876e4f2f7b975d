"""Print the `env` benchmark's figures as JSON (same as `marl-land bench env --json`)."""

import json
import sys

from marl_land.bench import env

if __name__ == "__main__":
    experiment = sys.argv[1] if len(sys.argv) > 1 else "paper"
    print(json.dumps(env.run(experiment), indent=2))
