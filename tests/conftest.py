"""Test-wide set-up."""

# pupil-apriltags 1.0.4 corrupts the heap when a Detector is destroyed (it frees its tag families, then
# writes into them), which aborts the interpreter at random later on. Importing marl_land's wrapper patches
# Detector.__del__ for every test, including those that use pupil_apriltags directly.
import marl_land.perception.apriltag  # noqa: F401
