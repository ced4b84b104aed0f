"""Training end to end on a tiny set: checkpoints, resume equals an uninterrupted run, ONNX export, CLI."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

torch = pytest.importorskip("torch", reason="torch is the train extra: pip install torch==2.13.0")
pytest.importorskip("onnx", reason="training exports ONNX with the onnx package")

from msight_train.detector import cli  # noqa: E402
from msight_train.detector.trainer import TrainConfig, lr_at, train  # noqa: E402
from tests.detection.helpers import image_with_box, write_coco  # noqa: E402


@pytest.fixture(scope="module")
def tiny_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("tiny")
    samples = [(image_with_box((10 + 8 * i, 20, 40 + 8 * i, 50), (255, 200, 200)), [([10 + 8 * i, 20, 40 + 8 * i, 50], 1 + i % 3)])
               for i in range(6)]  # fmt: skip
    return write_coco(root, samples)


def config(data: Path, out: Path, **kw) -> TrainConfig:  # noqa: ANN003
    base = {"img_size": 64, "epochs": 2, "batch_size": 4, "threads": 1, "log_every": 0, "warmup_epochs": 0.5}
    return TrainConfig(data=data, out_dir=out, **{**base, **kw})


def test_lr_schedule_warmup_and_drop() -> None:
    cfg = TrainConfig(data=Path("."), out_dir=Path("."), epochs=9, lr=1e-3, warmup_epochs=1)
    assert lr_at(cfg, 0, 0, 10) == pytest.approx(1e-5)
    assert lr_at(cfg, 0, 9, 10) == pytest.approx(1e-3)
    assert lr_at(cfg, 5, 0, 10) == pytest.approx(1e-3)
    assert lr_at(cfg, 6, 0, 10) == pytest.approx(1e-4)  # two thirds of 9 epochs


def test_resume_reproduces_an_uninterrupted_run(tiny_set: Path, tmp_path: Path) -> None:
    straight = train(config(tiny_set, tmp_path / "a", val_data=tiny_set))
    assert straight["epochs_done"] == 2 and Path(straight["onnx"]).is_file()
    assert set(straight["val"]["ap50"]) == {"car", "truck_bus_trailer", "motorcyclist_cyclist_pedestrian"}
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["images"] == 6
    twice = train(config([tiny_set, tiny_set], tmp_path / "c", epochs=1))  # several sets are concatenated
    assert json.loads((tmp_path / "c" / "summary.json").read_text())["images"] == 12 and twice["epochs_done"] == 1
    from msight_train.detector.export import export_checkpoint

    assert export_checkpoint(tmp_path / "c" / "last.pt", tmp_path / "c.onnx", (64, 64)).is_file()  # list config
    first = train(config(tiny_set, tmp_path / "b", max_minutes=0.0))  # budget spent: stops after epoch 1
    assert first["epochs_done"] == 1
    resumed = train(config(tiny_set, tmp_path / "b", resume=True))
    assert resumed["epochs_done"] == 2 and [h["epoch"] for h in resumed["history"]] == [1, 2]
    a = torch.load(tmp_path / "a" / "last.pt", weights_only=False)
    b = torch.load(tmp_path / "b" / "last.pt", weights_only=False)
    for key in ("model", "ema"):
        for name, tensor in a[key].items():
            torch.testing.assert_close(b[key][name], tensor, rtol=1e-5, atol=1e-6, msg=f"{key}.{name}")


def test_cli_arguments_and_errors(tiny_set: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    parser = argparse.ArgumentParser()
    cli.register(parser)
    args = parser.parse_args(["--data", str(tiny_set), "--img-size", "640", "--epochs", "3"])
    cfg = cli.config_from_args(args)
    assert cfg.img_size == 640 and cfg.epochs == 3 and cfg.batch_size == 8 and cfg.out_dir == tiny_set.parent / "detector-train"
    with pytest.raises(ValueError, match="multiple of 32"):
        cli.config_from_args(parser.parse_args(["--data", str(tiny_set), "--img-size", "100"]))
    two = cli.config_from_args(parser.parse_args(["--data", str(tiny_set), str(tiny_set), "--img-size", "64"]))
    assert two.data == [tiny_set, tiny_set]
    bad = parser.parse_args(["--data", str(tmp_path / "missing"), "--out", str(tmp_path / "o")])
    assert bad.handler(bad) == 2 and "data set not found" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [
    ["--max-minutes", "nan"],  # elapsed > nan is never true: the budget was silently ignored
    ["--max-minutes", "0"], ["--max-minutes", "-5"],
    ["--max-images", "-1"],  # [:-1] dropped the last image silently
    ["--max-images", "0"], ["--threads", "0"], ["--threads", "-2"], ["--lr", "nan"], ["--lr", "0"],
    ["--seed", "-1"],
])
def test_cli_refuses_bad_numbers_when_parsing(tiny_set: Path, argv: list[str]) -> None:
    parser = argparse.ArgumentParser()
    cli.register(parser)
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["--data", str(tiny_set), *argv])
    assert exc.value.code == 2


def test_export_from_checkpoint_at_another_size(tiny_set: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from msight_edge_perception.detection.detector import DetectorSettings, OnnxDetector

    train(config(tiny_set, tmp_path / "r", epochs=1))
    parser = argparse.ArgumentParser()
    cli.register(parser)
    args = parser.parse_args(["--export-from", str(tmp_path / "r" / "last.pt"), "--export-hw", "96x128",
                              "--out", str(tmp_path / "wide.onnx")])  # fmt: skip
    assert args.handler(args) == 0 and json.loads(capsys.readouterr().out)["onnx"] == str(tmp_path / "wide.onnx")
    det = OnnxDetector(DetectorSettings(model_path=tmp_path / "wide.onnx"))
    assert det.input_hw == (96, 128)
    bad = parser.parse_args(["--export-from", str(tmp_path / "r" / "last.pt"), "--export-hw", "100x128"])
    assert bad.handler(bad) == 2
