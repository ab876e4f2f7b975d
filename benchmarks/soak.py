"""Print the `soak` benchmark's figures as JSON (same as `marl-land bench soak --json`).

Arguments: [episodes without rendering (500)] [episodes with rendering (50)] [steps per episode (96)].
"""

import json
import sys

from marl_land.bench import soak

if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:4]]
    names = ("episodes", "render_episodes", "steps")
    print(json.dumps(soak.run(**dict(zip(names, args, strict=False))), indent=2))
