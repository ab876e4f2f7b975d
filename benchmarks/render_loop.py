"""Step the paper lab with both cameras rendered, nothing else: the harness of the renderer's race.

    python benchmarks/render_loop.py [STEPS] [--no-fix]

Flies both drones on a seeded wandering command for STEPS control steps (default 300; the env is reset
when both have landed), rendering every camera frame with the default renderer, and prints the steps and
wall time. ``--no-fix`` leaves Mesa llvmpipe's rasterizer thread count as the environment says
(``LP_NUM_THREADS``) instead of marl_land's 0, to show what the race checker finds without the fix
(``python benchmarks/memcheck.py race -- env LP_NUM_THREADS=1 python benchmarks/render_loop.py 300
--no-fix``).
"""

import sys
import time

import numpy as np

if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if "--no-fix" in sys.argv:
        import marl_land.sim.gl as gl

        gl.rasterize_in_calling_thread = lambda: None  # the threads LP_NUM_THREADS asks for
    from marl_land.envs.landing import LandingEnv

    steps = int(args[0]) if args else 300
    env = LandingEnv(world="paper_lab", render_cameras=True, max_cycles=10**9)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for k in range(steps):
        if not env.agents:
            env.reset(seed=k)
        env.step({a: np.array([*rng.uniform(-0.3, 0.3, 2), 0.3, 0.0], np.float32) for a in env.agents})
    env.close()
    print(f"render_loop: {steps} steps in {time.perf_counter() - t0:.1f} s", flush=True)
