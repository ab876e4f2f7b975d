"""Locating the data folders in a checkout and in an installed wheel."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

import marl_land
from marl_land import assets, weights

PACKAGE_DIR = Path(marl_land.__file__).resolve().parent
REPO_ROOT = PACKAGE_DIR.parent
IN_CHECKOUT = (REPO_ROOT / "pyproject.toml").is_file() and not (PACKAGE_DIR / "_data").exists()
checkout_only = pytest.mark.skipif(not IN_CHECKOUT, reason="needs the source checkout (editable install)")


# --------------------------------------------------------------------------------------------- checkout
@checkout_only
@pytest.mark.parametrize("kind", assets.KINDS)
def test_data_dir_in_checkout(kind):
    path = assets.data_dir(kind)
    assert path == REPO_ROOT / kind
    assert path.is_dir()


def test_kinds_are_the_four_folders():
    assert assets.KINDS == ("worlds", "agents", "experiments", "training")


def test_available_worlds():
    names = assets.available("worlds")
    assert "paper_lab" in names
    assert names == sorted(names)
    assert all(not n.endswith(".yaml") for n in names)


def test_resolve_by_name():
    path = assets.resolve("worlds", "paper_lab")
    assert path == assets.data_dir("worlds") / "paper_lab.yaml"
    assert path.is_file()


@pytest.mark.parametrize("as_path", [False, True], ids=["str", "Path"])
def test_resolve_by_absolute_path(tmp_path, as_path):
    world = tmp_path / "my_world.yaml"
    world.write_text("name: mine\n")
    got = assets.resolve("worlds", world if as_path else str(world))
    assert got == world.resolve()


def test_resolve_by_relative_path_and_other_suffix(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "w.yml").write_text("name: mine\n")
    assert assets.resolve("worlds", "sub/w.yml") == (tmp_path / "sub" / "w.yml").resolve()
    assert assets.resolve("worlds", "./sub/w.yml").is_absolute()


def test_resolve_expands_home(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    (tmp_path / "w.yaml").write_text("name: mine\n")
    assert assets.resolve("worlds", "~/w.yaml") == (tmp_path / "w.yaml").resolve()


def test_a_shipped_name_is_not_shadowed_by_a_folder_of_that_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper_lab").mkdir()
    assert assets.resolve("worlds", "paper_lab") == assets.data_dir("worlds") / "paper_lab.yaml"


def test_unknown_name_lists_what_ships():
    with pytest.raises(ValueError) as info:
        assets.resolve("worlds", "no_such_world")
    msg = str(info.value)
    assert "'no_such_world'" in msg
    assert msg.endswith("available: " + ", ".join(assets.available("worlds")))
    assert "paper_lab" in msg and "\n" not in msg


@pytest.mark.parametrize("name", ["missing.yaml", "missing.yml", "some/dir/missing"])
def test_missing_path_says_file_not_found(tmp_path, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="world file not found"):
        assets.resolve("worlds", name)


@pytest.mark.parametrize("call", ["data_dir", "available", "resolve"])
def test_unknown_kind(call):
    fn = getattr(assets, call)
    args = ("robots", "x") if call == "resolve" else ("robots",)
    with pytest.raises(
        ValueError, match=r"unknown data kind 'robots'.*worlds, agents, experiments, training"
    ):
        fn(*args)


def test_unknown_kind_even_for_an_existing_file(tmp_path):
    world = tmp_path / "w.yaml"
    world.write_text("name: mine\n")
    with pytest.raises(ValueError, match="unknown data kind 'world'"):
        assets.resolve("world", world)  # type: ignore[arg-type]


def test_model_path():
    path = assets.model_path("tello.urdf")
    assert path == assets.data_dir("worlds") / "models" / "tello.urdf"
    assert path.is_file()
    with pytest.raises(ValueError, match=r"model file not found: .*level1_quad\.urdf, tello\.urdf"):
        assets.model_path("no_such_drone.urdf")


# ------------------------------------------------------------------------------------------------ wheel
@pytest.fixture(scope="module")
def wheel_site(tmp_path_factory) -> tuple[Path, Path]:
    """Build the wheel from the checkout (offline, no isolation) and install it with --target."""
    if not IN_CHECKOUT:
        pytest.skip("needs the source checkout to build the wheel from")
    tmp = tmp_path_factory.mktemp("wheel")
    dist = tmp / "dist"
    subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(dist), str(REPO_ROOT)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = dist.glob("marl_land-*.whl")
    site = tmp / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-index",
            "--target",
            str(site),
            str(wheel),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return wheel, site


def _run_installed(site: Path, cwd: Path, argv: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site)}
    env.pop("PYTHONHOME", None)
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_wheel_contents(wheel_site):
    wheel, _ = wheel_site
    names = set(zipfile.ZipFile(wheel).namelist())
    for required in (
        "marl_land/_data/worlds/paper_lab.yaml",
        "marl_land/_data/worlds/models/tello.urdf",
        "marl_land/_data/worlds/models/level1_quad.urdf",
        "marl_land/_data/training/detector_train.yaml",
        "marl_land/_data/training/level2_ppo_train.yaml",
        "marl_land/assets.py",
        "marl_land/sim/world.py",
    ):
        assert required in names, required
    assert not [n for n in names if n.startswith(("tests/", "worlds/", "benchmarks/"))]
    (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
    assert "marl-land = marl_land.cli:main" in zipfile.ZipFile(wheel).read(entry_points).decode()
    # The weights that ship are the manifest's, and no training checkpoint (tests/test_weights.py).
    prefix = "marl_land/_data/agents/weights/"
    manifest = weights.load_manifest()
    shipped = sorted(n[len(prefix) :] for n in names if n.startswith(prefix))
    cards = sorted(p.name for p in weights.weights_dir().glob(weights.CARD_PATTERN))
    assert shipped == sorted([*manifest.files, weights.MANIFEST_NAME, *cards])
    assert not [n for n in names if "checkpoints/" in n or weights.is_excluded(n, manifest.exclude)]


WHEEL_CHECK = textwrap.dedent(
    """
    import json, sys
    from pathlib import Path

    site, repo = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve()
    entries = [Path(p).resolve() if p else Path.cwd() for p in sys.path]
    # PYTHONPATH comes before the venv's editable .pth entry, which points at the checkout.
    assert site in entries, sys.path
    if repo in entries:
        assert entries.index(site) < entries.index(repo), sys.path

    import marl_land, marl_land.assets, marl_land.config
    from marl_land.sim.airframe import Airframe
    from marl_land.sim.world import World

    pkg = Path(marl_land.__file__).resolve().parent
    assert pkg == site / "marl_land", marl_land.__file__
    worlds = marl_land.assets.data_dir("worlds")
    assert worlds == site / "marl_land" / "_data" / "worlds", worlds
    world_file = marl_land.assets.resolve("worlds", "paper_lab")
    assert world_file == worlds / "paper_lab.yaml", world_file
    spec = marl_land.config.load_world("paper_lab")
    assert spec.name == "paper_lab"
    frames = {}
    for name in ("tello", "level1_quad"):
        af = Airframe.from_urdf(name)
        assert af.urdf_path.resolve().is_relative_to(site), af.urdf_path
        frames[name] = af.mass
    with World("paper_lab") as world:  # pybullet loads the shipped URDFs
        assert set(world.drones) == {"level_1", "level_2"}
    print(json.dumps({"file": marl_land.__file__, "masses": frames}))
    """
)


@pytest.mark.slow
def test_installed_wheel_finds_its_data(wheel_site, tmp_path):
    _, site = wheel_site
    work = tmp_path / "elsewhere"
    work.mkdir()
    assert not work.resolve().is_relative_to(REPO_ROOT)
    proc = _run_installed(site, work, [sys.executable, "-c", WHEEL_CHECK, str(site), str(REPO_ROOT)])
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(result["file"]).resolve().is_relative_to(site.resolve())
    assert all(m > 0 for m in result["masses"].values())


@pytest.mark.slow
def test_installed_console_script_lists_worlds(wheel_site, tmp_path):
    _, site = wheel_site
    script = site / "bin" / "marl-land"
    assert script.is_file()
    proc = _run_installed(site, tmp_path, [sys.executable, str(script), "worlds", "--json"])
    assert proc.returncode == 0, proc.stderr
    assert "paper_lab" in json.loads(proc.stdout)
    assert json.loads(proc.stdout) == assets.available("worlds")


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["agents", "experiments", "training"])
def test_installed_wheel_lists_what_the_checkout_ships(wheel_site, tmp_path, kind):
    _, site = wheel_site
    proc = _run_installed(site, tmp_path, [sys.executable, str(site / "bin" / "marl-land"), kind, "--json"])
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == assets.available(kind)


@pytest.mark.slow
def test_installed_wheel_refuses_a_corrupt_shipped_file_in_one_line(wheel_site, tmp_path):
    """``marl-land run ci_smoke`` from the wheel with its detector's ONNX file corrupted: one error line
    naming the file, exit code 2, no traceback and no run directory."""
    _, site = wheel_site
    copy = tmp_path / "site"
    shutil.copytree(site, copy, symlinks=True)  # the module's install stays intact
    onnx = copy / "marl_land" / "_data" / "agents" / "weights" / "level1_yolov4tiny.onnx"
    data = bytearray(onnx.read_bytes())
    data[len(data) // 2] ^= 0xFF
    onnx.write_bytes(bytes(data))
    out = tmp_path / "run"
    argv = [sys.executable, str(copy / "bin" / "marl-land"), "run", "ci_smoke", "--out", str(out)]
    proc = _run_installed(copy, tmp_path, argv)
    lines = [ln for ln in proc.stderr.splitlines() if ln and not ln.startswith("pybullet build")]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("marl-land: error: "), proc.stderr
    assert f"{onnx}: does not match the weights manifest" in lines[0]
    assert not out.exists()


@pytest.mark.slow
def test_the_wheel_never_ships_a_checkpoint(tmp_path):
    """A project with this pyproject.toml and training outputs on disk beside the weights (as a checkout
    after training has them): the wheel holds none of them."""
    if not IN_CHECKOUT:
        pytest.skip("needs the source checkout's pyproject.toml")
    project = tmp_path / "project"
    for name in ("pyproject.toml", "README.md", "LICENSE"):  # no .gitignore: the pyproject alone
        (project / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(REPO_ROOT / name, project / name)
    (project / "marl_land").mkdir()
    (project / "marl_land" / "__init__.py").write_text("")
    for kind in assets.KINDS:
        (project / kind).mkdir()
        (project / kind / "x.yaml").write_text("{}\n")
    folder = project / "agents" / "weights"
    outputs = ["checkpoints/level1_v1_epoch22.pt", "sub/checkpoints/a.zip", "best.pt", "last.pt",
               "level1_yolov4tiny_v1_epoch22.pt", "level1_yolov4tiny.onnx.tmp"]  # fmt: skip
    for rel in [*outputs, "level1_yolov4tiny.pt", "MANIFEST.yaml"]:
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_bytes(b"w")
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(dist), str(project)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = dist.glob("marl_land-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    prefix = "marl_land/_data/agents/weights/"
    assert sorted(n for n in names if n.startswith(prefix)) == [
        prefix + "MANIFEST.yaml",
        prefix + "level1_yolov4tiny.pt",
    ]
    assert "marl_land/_data/worlds/x.yaml" in names and "marl_land/__init__.py" in names
