# A GitHub Actions workflow that flies marl_land's headless CI episodes on every push: copy it to
# .github/workflows/marl-land.yml in your repository. It fails the job when an expectation of the
# experiment fails (exit 1) or the file is wrong (exit 2), and publishes the JUnit report and the run
# directory (summary, plots, the video of episode 0) as artifacts.
name: marl-land landing checks
on: [push, pull_request]

jobs:
  landing:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    env:
      MARL_LAND_JUNIT: reports/marl-land.xml
      MARL_LAND_OUT: runs/ci_smoke
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: EGL and Mesa for the fast gl renderer (without them marl_land falls back to TinyRenderer)
        run: sudo apt-get update && sudo apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri
      # marl_land is not on a package index. This installs the checked-out repository (your fork of
      # marl_land). From another repository, pin a tag or commit instead:
      #   pip install "marl_land @ git+https://github.com/YOUR_ORG/marl_land@YOUR_TAG"
      - name: Install (CPU torch first, so pip does not pull a CUDA build)
        run: |
          pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
          pip install .
      - name: Fly the headless episodes and check the expectations
        # Your own experiment file works the same: marl-land run ./experiments/my_policy.yaml --check
        run: |
          marl-land renderer                # which renderer draws the cameras here, and why
          marl-land run ci_smoke --check --expect 'collision_rate<=0'
      - name: Test report
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: reports/marl-land.xml
      - name: Run directory (summary.md, plots, video)
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: marl-land-run
          path: runs/ci_smoke
