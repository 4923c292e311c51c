"""The Darknet -> ONNX conversion against OpenCV's own Darknet importer, on real photos.

Needs scripts/model.sh to have run (the CI does; a missing file is a failure, not a skip).
"""
import os
import sys

import cv2
import numpy as np
import onnxruntime as ort
import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "models"))
import darknet2onnx  # noqa: E402

DARKNET = os.path.join(ROOT, ".cache", "yolov3-tiny")
CFG = os.path.join(DARKNET, "yolov3-tiny.cfg")
WEIGHTS = os.path.join(DARKNET, "yolov3-tiny.weights")
ONNX = os.path.join(ROOT, "models", "yolov3-tiny.onnx")
PHOTOS = os.path.join(ROOT, ".cache", "darknet", "data")
NAMES = open(os.path.join(ROOT, "models", "coco.names")).read().splitlines()


def blob(photo):
    img = cv2.imread(os.path.join(PHOTOS, photo))
    assert img is not None, f"cannot read {photo}: run scripts/model.sh"
    return cv2.dnn.blobFromImage(img, 1 / 255.0, (416, 416), swapRB=True, crop=False)


@pytest.fixture(scope="module")
def both():
    net = cv2.dnn.readNetFromDarknet(CFG, WEIGHTS)
    sess = ort.InferenceSession(ONNX, providers=["CPUExecutionProvider"])

    def run(photo):
        b = blob(photo)
        net.setInput(b)
        ref = np.concatenate(net.forward(net.getUnconnectedOutLayersNames()), 0)
        out = sess.run(None, {"images": b})[0][0]
        return ref, out

    return run


@pytest.mark.parametrize("photo", ["dog.jpg", "person.jpg", "horses.jpg"])
def test_conversion_matches_opencv_row_by_row(both, photo):
    ref, out = both(photo)
    assert out.shape == ref.shape == (2535, 85)
    # OpenCV gives boxes relative to the input; ours are in input pixels (YOLOv5 layout).
    assert np.abs(out[:, :4] / 416.0 - ref[:, :4]).max() < 1e-4
    assert np.abs(out[:, 4] - ref[:, 4]).max() < 1e-4
    # OpenCV reports objectness x class probability, zeroed below its threshold (0.2).
    conf = out[:, 4:5] * out[:, 5:]
    kept = ref[:, 5:] > 0
    assert kept.sum() > 0
    assert np.abs(conf[kept] - ref[:, 5:][kept]).max() < 1e-4


@pytest.mark.parametrize("photo,expected", [("dog.jpg", {"dog", "car"}), ("person.jpg", {"person", "dog"})])
def test_expected_classes_are_found(both, photo, expected):
    _, out = both(photo)
    conf = out[:, 4:5] * out[:, 5:]
    found = {NAMES[c] for c in np.unique(conf.argmax(1)[conf.max(1) > 0.3])}
    assert expected <= found, found


def test_truncated_weights_are_refused_with_the_reason(tmp_path):
    short = tmp_path / "short.weights"
    short.write_bytes(open(WEIGHTS, "rb").read()[:100000])
    with pytest.raises(darknet2onnx.ConversionError, match="ran out of weights"):
        darknet2onnx.convert(CFG, str(short))


def test_weights_that_do_not_fit_the_cfg_are_refused(tmp_path):
    long = tmp_path / "long.weights"
    long.write_bytes(open(WEIGHTS, "rb").read() + b"\0" * 64)
    with pytest.raises(darknet2onnx.ConversionError, match="left over"):
        darknet2onnx.convert(CFG, str(long))


def test_a_malformed_cfg_names_the_line(tmp_path):
    bad = tmp_path / "bad.cfg"
    bad.write_text("[net]\nwidth=416\n[convolutional\nfilters=16\n")
    with pytest.raises(darknet2onnx.ConversionError, match=r"bad.cfg:3"):
        darknet2onnx.parse_cfg(str(bad))
