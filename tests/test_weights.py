"""The shipped weights' manifest (``marl_land.weights``): every shipped file listed with its digest, and a
corrupt shipped file refused by every loader with one line naming it."""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import pytest
import tomllib

from marl_land import assets, cli, weights
from marl_land.config import load_agent, load_world
from marl_land.detection.detector import Detector
from marl_land.policies.learned import load_model_policy
from marl_land.policies.registry import build_policy

SHIPPED = assets.data_dir("agents") / "weights"
REPO = Path(__file__).resolve().parent.parent
DT = 1.0 / 48.0


def _has_onnxruntime() -> bool:
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


needs_ort = pytest.mark.skipif(not _has_onnxruntime(), reason="needs onnxruntime")


# ------------------------------------------------------------------------------------- what ships
def test_every_shipped_file_is_listed_and_its_digest_matches():
    manifest = weights.load_manifest()
    files = sorted(p.relative_to(SHIPPED).as_posix() for p in SHIPPED.rglob("*") if p.is_file())
    shipped = [f for f in files if f != "MANIFEST.yaml" and not f.startswith("MODEL_CARD")]
    assert shipped, "no weights ship"
    assert sorted(manifest.files) == shipped, "update agents/weights/MANIFEST.yaml (--write)"
    for name, entry in manifest.files.items():
        data = (SHIPPED / name).read_bytes()
        assert entry.sha256 == hashlib.sha256(data).hexdigest(), f"{name}: changed without --write"
        assert entry.bytes == len(data), name
        assert (SHIPPED / entry.card).is_file(), (name, entry.card)
        assert entry.what and not entry.what.startswith(weights.TODO), name
    assert weights.check() == []


def test_no_checkpoint_in_the_shipped_folder():
    exclude = weights.load_manifest().exclude
    assert {"checkpoints/", "best.pt", "last.pt", "*_epoch*.pt"} <= set(exclude)
    rels = [p.relative_to(SHIPPED).as_posix() for p in SHIPPED.rglob("*")]
    assert not [r for r in rels if "checkpoints" in r or weights.is_excluded(r, exclude)]


def test_the_wheel_and_sdist_exclude_what_the_manifest_excludes():
    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    excluded = config["tool"]["hatch"]["build"]["exclude"]
    wanted = ["/agents/weights/**/" + p for p in weights.load_manifest().exclude]
    assert excluded == wanted
    # force-include would ship everything on disk, ignoring `exclude`.
    assert "force-include" not in config["tool"]["hatch"]["build"]["targets"]["wheel"]


@pytest.mark.parametrize(
    ("path", "excluded"),
    [
        ("checkpoints/a.pt", True),
        ("x/checkpoints/b.onnx", True),
        ("best.pt", True),
        ("sub/last.pt", True),
        ("level1_yolov4tiny_v1_epoch22.pt", True),
        ("level1_yolov4tiny.onnx.tmp", True),
        ("level1_yolov4tiny.pt", False),
        ("checkpoints.pt", False),
        ("level2_ppo.zip", False),
    ],
)
def test_is_excluded(path, excluded):
    assert weights.is_excluded(path, weights.load_manifest().exclude) is excluded


# --------------------------------------------------------------------------------- corrupt files
def _flip(path: Path) -> None:
    """Invert 16 bytes in the middle of a file (tensor data: the file still parses)."""
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 16] = bytes(b ^ 0xFF for b in data[mid : mid + 16])
    path.write_bytes(bytes(data))


@pytest.fixture
def shipped_copy(tmp_path, monkeypatch):
    """An ``agents/`` folder in ``tmp_path`` that ``assets.data_dir("agents")`` returns: the agent files
    linked, ``weights/`` holding the manifest and links to the shipped files; ``corrupt(name)`` replaces a
    link with a copy whose bytes are flipped."""
    agents = tmp_path / "agents"
    (agents / "weights").mkdir(parents=True)
    for entry in assets.data_dir("agents").iterdir():
        if entry.name != "weights":
            (agents / entry.name).symlink_to(entry)
    for entry in SHIPPED.iterdir():
        if entry.is_file():
            (agents / "weights" / entry.name).symlink_to(entry)  # resolves outside: not checked
    (agents / "weights" / "MANIFEST.yaml").unlink()
    shutil.copy(SHIPPED / "MANIFEST.yaml", agents / "weights" / "MANIFEST.yaml")
    real = assets.data_dir
    monkeypatch.setattr(assets, "data_dir", lambda kind: agents if kind == "agents" else real(kind))

    def corrupt(name: str) -> Path:
        file = agents / "weights" / name
        file.unlink()
        shutil.copy(SHIPPED / name, file)
        _flip(file)
        return file

    return corrupt


def _assert_refused(message: str, file: Path) -> None:
    entry = weights.load_manifest(file.parent).files[file.name]
    assert "\n" not in message
    assert message.startswith(f"{file}: does not match the weights manifest "), message
    assert f"expected {entry.sha256[:12]}..." in message
    assert f"sha256 {weights.sha256(file)[:12]}..." in message
    assert "python -m marl_land.weights --write" in message


@pytest.mark.parametrize(
    ("name", "backend"),
    [
        ("level1_yolov4tiny.pt", "torch"),
        pytest.param("level1_yolov4tiny.onnx", "auto", marks=needs_ort),
        pytest.param("level1_yolov4tiny.onnx", "onnx", marks=needs_ort),
        pytest.param("level1_yolov4tiny.pt", "auto", marks=needs_ort),
    ],
)
def test_a_corrupt_shipped_detector_file_is_refused(shipped_copy, name, backend):
    file = shipped_copy(name)
    with pytest.raises(weights.WeightsMismatchError) as info:
        Detector.load(backend=backend)  # no fallback to torch with "auto": the install is broken
    _assert_refused(str(info.value), file)


def test_a_corrupt_shipped_two_class_detector_is_refused(shipped_copy):
    file = shipped_copy("drones_yolov4tiny.pt")
    with pytest.raises(ValueError) as info:
        Detector.load(file, backend="torch")
    _assert_refused(str(info.value), file)


def test_a_corrupt_shipped_ppo_model_is_refused_when_the_policy_is_built(shipped_copy):
    file = shipped_copy("level2_ppo.zip")
    with pytest.raises(ValueError) as info:
        load_model_policy(file)
    _assert_refused(str(info.value), file)
    with pytest.raises(ValueError) as info:
        build_policy(load_agent("level2_ppo"), load_world("paper_lab"), DT)
    _assert_refused(str(info.value), file)


def test_own_weights_and_unlisted_files_are_not_checked(shipped_copy, tmp_path):
    own = tmp_path / "mine" / "level1_yolov4tiny.pt"
    own.parent.mkdir()
    shutil.copy(SHIPPED / "level1_yolov4tiny.pt", own)
    _flip(own)
    weights.verify_shipped(own)  # the user's own file: not the manifest's business
    unlisted = assets.data_dir("agents") / "weights" / "my_export.pt"
    shutil.copy(own, unlisted)
    weights.verify_shipped(unlisted)
    weights.verify_shipped(tmp_path / "missing.pt")  # the loader reports a missing file
    assert "my_export.pt: not in MANIFEST.yaml" in "\n".join(weights.check())


def test_a_file_is_hashed_once_until_it_changes(tmp_path, monkeypatch):
    file = tmp_path / "w.bin"
    file.write_bytes(b"a" * 1000)
    calls = []
    real = hashlib.sha256
    monkeypatch.setattr(weights.hashlib, "sha256", lambda: calls.append(1) or real())
    first = weights.sha256(file)
    assert weights.sha256(file) == first and len(calls) == 1
    file.write_bytes(b"b" * 1000)
    os.utime(file, ns=(1, 1))  # another mtime, whatever the file system's resolution
    assert weights.sha256(file) == real(b"b" * 1000).hexdigest() and len(calls) == 2


@pytest.mark.slow  # builds the experiment's policies: about a second
def test_the_cli_refuses_a_corrupt_shipped_file_in_one_line(shipped_copy, tmp_path, capfd):
    file = shipped_copy("level1_yolov4tiny.onnx" if _has_onnxruntime() else "level1_yolov4tiny.pt")
    out = tmp_path / "run"
    code = cli.main(["run", "ci_smoke", "--out", str(out), "--workers", "1"])
    # PyBullet's banner ("pybullet build time: ...", from C on import) is not the CLI's.
    err = [ln for ln in capfd.readouterr().err.splitlines() if ln and not ln.startswith("pybullet build")]
    assert code == 2
    assert len(err) == 1, err
    assert err[0].startswith("marl-land: error: ") and str(file) in err[0]
    assert "does not match the weights manifest" in err[0]
    assert not out.exists()  # refused before the run directory is made


# ------------------------------------------------------------------------------------ regenerate
def test_write_keeps_cards_and_lists_new_files(tmp_path, capsys):
    folder = tmp_path / "weights"
    folder.mkdir()
    shutil.copy(SHIPPED / "MANIFEST.yaml", folder / "MANIFEST.yaml")
    (folder / "MODEL_CARD.md").write_text("card\n")
    (folder / "MODEL_CARD_level2_ppo.md").write_text("card\n")
    (folder / "level2_ppo.zip").write_bytes(b"retrained")
    (folder / "new_net.onnx").write_bytes(b"new")
    (folder / "checkpoints").mkdir()
    (folder / "checkpoints" / "epoch3.pt").write_bytes(b"ckpt")
    (folder / "best.pt").write_bytes(b"ckpt")
    assert weights.main(["--dir", str(folder)]) == 1  # listed files missing, new ones unlisted
    assert weights.main(["--write", "--dir", str(folder)]) == 1  # the new file's `what` is a TODO
    manifest = weights.load_manifest(folder)
    assert sorted(manifest.files) == ["level2_ppo.zip", "new_net.onnx"]
    ppo = manifest.files["level2_ppo.zip"]
    assert ppo.sha256 == hashlib.sha256(b"retrained").hexdigest() and ppo.bytes == 9
    assert ppo.what == weights.load_manifest().files["level2_ppo.zip"].what  # kept
    assert manifest.files["new_net.onnx"].card == "MODEL_CARD.md"
    assert weights.check(folder) == ["new_net.onnx: `what` not written"]
    assert manifest.exclude == weights.load_manifest().exclude
    assert "new_net.onnx: `what` not written" in capsys.readouterr().err
