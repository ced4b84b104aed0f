"""An INT8 copy of the exported predictor for the edge's CPU, and the check that it says the same.

Why: at 50 objects the encoder's weight MatMuls are ~2/3 of the call and already run near the
core's float32 peak, so int8 is what is left (issue #6: tracker + predictor <= 5 ms). onnxruntime's
dynamic quantisation stores those weights as int8 per output channel and quantises each input on
the fly; the file needs nothing but onnxruntime at run time.

Kept float: the first weight MatMul (the embedding) and the last ones (the mean and variance
heads); on the held-out scenes that cut the p99 drift over the five steps by a quarter (171 ->
128 mm) for 2 % more time.
``reduce_range`` (7-bit weights): this CPU has AVX2 without VNNI, where onnxruntime's u8 x s8
kernel can saturate.

The check (``drift``): on held-out scenes, how far the int8 means at 1.2 s move from the float
file's, next to how far the float file's own means move when its input histories get 1 cm of
noise. A tracker's histories are noisy by tens of centimetres, so an int8 file whose change
is no larger than the 1 cm reference changes nothing a user can see. ``acceptable`` compares p99s.
"""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path

import numpy as np

from msight_edge_perception.geometry.workflow import sha256_of
from msight_edge_perception.tracking import OnnxPredictor
from msight_train.predictor.dataset import Scenes

log = logging.getLogger(__name__)
QUANTIZATION = "onnxruntime dynamic int8: encoder weight MatMuls per channel, reduce_range; embedding and heads float"
REFERENCE_NOISE_M = 0.01  # the float file's sensitivity to this much input noise is the budget
BUDGET_FACTOR = 1.5  # int8 drift p99 may be this many times the reference p99


def int8_path_for(fp32_path: Path) -> Path:
    """``predictor.onnx`` -> ``predictor_int8.onnx`` beside it."""
    return fp32_path.with_name(f"{fp32_path.stem}_int8{fp32_path.suffix}")


def weight_matmuls(model) -> tuple[list[str], list[str]]:  # noqa: ANN001 - onnx.ModelProto
    """(encoder MatMuls to quantise, the others), among MatMuls whose weight is an initializer.

    Structural, so it does not depend on names: the first one in graph order is the embedding;
    one from which no other weight MatMul can be reached is an output head."""
    weights = {i.name for i in model.graph.initializer}
    nodes = [n for n in model.graph.node if n.op_type == "MatMul" and len(n.input) == 2 and n.input[1] in weights]
    consumers: dict[str, list] = {}
    for node in model.graph.node:
        for name in node.input:
            consumers.setdefault(name, []).append(node)
    names = {n.name for n in nodes}

    def feeds_another(node) -> bool:  # noqa: ANN001
        seen, stack = set(), list(node.output)
        while stack:
            for nxt in consumers.get(stack.pop(), []):
                if nxt.name in names:
                    return True
                if nxt.name not in seen:
                    seen.add(nxt.name)
                    stack.extend(nxt.output)
        return False

    keep_float = {nodes[0].name} if nodes else set()
    keep_float |= {n.name for n in nodes if not feeds_another(n)}
    return [n.name for n in nodes if n.name not in keep_float], sorted(keep_float)


def quantize_predictor(src: Path, dst: Path) -> Path:
    """Write the INT8 copy of the predictor ``src`` to ``dst``; its metadata names the source file."""
    import onnx
    import onnxruntime as ort
    from onnxruntime.quantization import QuantType, quantize_dynamic

    src, dst = Path(src), Path(dst)
    with tempfile.TemporaryDirectory() as tmp:
        # The shipped file stores weights as float16 behind Cast nodes; quantize_dynamic only
        # takes a MatMul whose weight is an initializer, so fold the Casts first (basic level:
        # portable constant folding, nothing specific to this CPU).
        folded = Path(tmp) / "folded.onnx"
        options = ort.SessionOptions()
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_BASIC
        options.optimized_model_filepath = str(folded)
        ort.InferenceSession(str(src), options, providers=["CPUExecutionProvider"])
        encoder, _ = weight_matmuls(onnx.load(str(folded)))
        if not encoder:
            raise ValueError(f"{src}: no encoder MatMul with a weight initializer to quantise")
        out = Path(tmp) / "int8.onnx"
        quantize_dynamic(str(folded), str(out), op_types_to_quantize=["MatMul"], nodes_to_quantize=encoder,
                         per_channel=True, reduce_range=True, weight_type=QuantType.QInt8)  # fmt: skip
        proto = onnx.load(str(out))
    # Saving the optimised graph declares every domain onnxruntime knows; keep the ones used.
    used = {n.domain for n in proto.graph.node}
    kept = [o for o in proto.opset_import if o.domain in used or o.domain in ("", "ai.onnx")]
    del proto.opset_import[:]
    proto.opset_import.extend(kept)
    meta = {p.key: p.value for p in proto.metadata_props}
    meta |= {"quantization": QUANTIZATION, "source": src.name, "source_sha256": sha256_of(src),
             "onnxruntime_version": ort.__version__}  # fmt: skip
    onnx.helper.set_model_props(proto, meta)
    dst.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(proto, str(dst))
    return dst


def drift(fp32_path: Path, int8_path: Path, scenes: Scenes, *, step: int = 3, every: int = 1, seed: int = 0) -> dict:
    """How far the int8 means at ``step`` (3: 1.2 s) move from the float file's, per object (max
    over x and y), next to the float file's own move under ``REFERENCE_NOISE_M`` input noise; in
    metres, and in units of the float file's predicted standard deviation."""
    fp32, int8 = OnnxPredictor(fp32_path), OnnxPredictor(int8_path)
    rng = np.random.default_rng(seed)
    moved: dict[str, list[np.ndarray]] = {"int8": [], "reference": []}
    in_sigma: dict[str, list[np.ndarray]] = {"int8": [], "reference": []}
    for s in range(0, scenes.n_scenes, every):
        past = scenes.past[scenes.start[s] : scenes.start[s + 1]]
        if not len(past):
            continue
        mean, var = fp32.predict(past)
        sigma = np.sqrt(var[:, step - 1])
        for key, other in (("int8", int8.predict(past)[0]),
                           ("reference", fp32.predict(past + rng.normal(0.0, REFERENCE_NOISE_M, past.shape))[0])):  # fmt: skip
            delta = np.abs(other[:, step - 1] - mean[:, step - 1])
            moved[key].append(delta.max(axis=1))
            in_sigma[key].append((delta / sigma).max(axis=1))
    report: dict = {"objects": int(sum(len(m) for m in moved["int8"])), "horizon_s": step * fp32.dt_s,
                    "reference_noise_m": REFERENCE_NOISE_M}  # fmt: skip
    for key in moved:
        d, z = np.concatenate(moved[key]), np.concatenate(in_sigma[key])
        report[key] = {"p50_m": float(np.median(d)), "p99_m": float(np.percentile(d, 99)), "max_m": float(d.max()),
                       "p99_sigma": float(np.percentile(z, 99)), "max_sigma": float(z.max())}  # fmt: skip
    report["acceptable"] = bool(report["int8"]["p99_m"] <= BUDGET_FACTOR * report["reference"]["p99_m"])
    return report


def write_int8_copy(fp32_path: Path, scenes: Scenes) -> dict:
    """Quantise ``fp32_path`` and check the drift on ``scenes``; only a copy that passes replaces
    ``int8_path_for`` it. One that fails is not written, and an existing copy stays only if it was
    made from this very float file (the edge checks that too, and runs the float file otherwise)."""
    fp32_path = Path(fp32_path)
    dst = int8_path_for(fp32_path)
    candidate = quantize_predictor(fp32_path, dst.with_name(f".{dst.name}.candidate"))
    try:
        report = drift(fp32_path, candidate, scenes) | {"path": str(dst), "written": False}
        if report["acceptable"]:
            os.replace(candidate, dst)
            report["written"] = True
            log.info("wrote %s: means at 1.2 s move %.3f m p99 (float file under %.0f cm noise: %.3f m)", dst,
                     report["int8"]["p99_m"], 100 * REFERENCE_NOISE_M, report["reference"]["p99_m"])  # fmt: skip
            return report
    finally:
        candidate.unlink(missing_ok=True)
    log.warning("int8 copy moves the means at 1.2 s by %.3f m (p99), more than %.1f x the float file's "
                "%.3f m under %.0f cm input noise: not written; the edge will run %s",
                report["int8"]["p99_m"], BUDGET_FACTOR, report["reference"]["p99_m"],
                100 * REFERENCE_NOISE_M, fp32_path.name)  # fmt: skip
    remove_stale_copy(fp32_path)
    return report


def remove_stale_copy(fp32_path: Path) -> bool:
    """Delete the int8 copy beside ``fp32_path`` unless it was made from it; True if deleted."""
    dst = int8_path_for(Path(fp32_path))
    if not dst.is_file():
        return False
    try:
        fresh = OnnxPredictor(dst).metadata.get("source_sha256") == sha256_of(fp32_path)
    except (ValueError, RuntimeError):
        fresh = False
    if not fresh:
        dst.unlink()
        log.warning("removed %s: it was not made from %s", dst, Path(fp32_path).name)
    return not fresh


def main(argv: list[str] | None = None) -> int:
    """Write the int8 copy of an exported predictor without retraining it (no torch needed)."""
    import argparse
    import json
    import sys

    from msight_edge_perception.tracking import DEFAULT_MODEL
    from msight_train.predictor.pipeline import PipelineOptions, load_scenes

    parser = argparse.ArgumentParser(prog="python -m msight_train.predictor.quantize", description=main.__doc__)
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="the float file (default: the shipped one)")
    parser.add_argument("--recording", type=Path, action="append", required=True,
                        help="twin traffic the model was trained on; its held-out part checks the copy")  # fmt: skip
    parser.add_argument("--held-out", type=float, default=0.2, help="as in training (default: %(default)s)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        _, _, tests, _ = load_scenes(PipelineOptions(recordings=args.recording, held_out=args.held_out))
        report = write_int8_copy(args.model, tests["truth"])
    except (ValueError, FileNotFoundError) as exc:
        sys.stderr.write(f"{parser.prog}: error: {exc}\n")
        return 2
    sys.stdout.write(json.dumps(report, indent=1) + "\n")
    return 0 if report["written"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
