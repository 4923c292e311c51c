#!/usr/bin/env python3
"""Convert a Darknet YOLOv3(-tiny) cfg + weights into an ONNX model (numpy + onnx only).

The output has the layout of a YOLOv5 ONNX export, so one post-processing serves both:
input `images` [1, 3, H, W] RGB scaled 0..1; output `output` [1, N, 5 + classes] with
rows (cx, cy, w, h) in input pixels, objectness, and per-class probabilities (sigmoids;
the confidence of a class is objectness x its probability). Rows are ordered head by
head (as the cfg lists its [yolo] layers), then cell (row-major), then anchor, which is
also the order of OpenCV's Darknet importer, so the two can be compared row by row.

What Darknet does that a naive conversion gets wrong:
- batch norm is folded into the convolution (Darknet's epsilon is 1e-6, not 1e-5);
- `pad=1` means padding size // 2, not 1;
- a maxpool pads size - 1 at the bottom/right only (so the 2x2 stride-1 pool keeps 13x13);
- the weights header's `seen` is 64-bit from version 0.2 on;
- the yolo heads decode with the anchors of their `mask`, in input pixels.

Usage: darknet2onnx.py CFG WEIGHTS OUT.onnx
"""
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper


class ConversionError(Exception):
    pass


def parse_cfg(path):
    """The cfg as a list of (section, {key: value}) in file order."""
    sections = []
    with open(path) as f:
        for lineno, raw in enumerate(f, 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            if line.startswith("["):
                if not line.endswith("]"):
                    raise ConversionError(f"{path}:{lineno}: unterminated section header {line!r}")
                sections.append((line[1:-1].strip(), {}))
            elif "=" in line:
                if not sections:
                    raise ConversionError(f"{path}:{lineno}: key before any section")
                k, v = line.split("=", 1)
                sections[-1][1][k.strip()] = v.strip()
            else:
                raise ConversionError(f"{path}:{lineno}: expected key=value, got {line!r}")
    if not sections or sections[0][0] not in ("net", "network"):
        raise ConversionError(f"{path}: the first section must be [net]")
    return sections


class Weights:
    def __init__(self, path):
        data = open(path, "rb").read()
        if len(data) < 16:
            raise ConversionError(f"{path}: {len(data)} bytes is too short for a Darknet header")
        major, minor, _rev = np.frombuffer(data, np.int32, 3)
        seen_bytes = 8 if (major * 10 + minor) >= 2 and major < 1000 and minor < 1000 else 4
        self.path = path
        self.buf = np.frombuffer(data, np.float32, offset=12 + seen_bytes)
        self.pos = 0

    def take(self, n, what):
        if self.pos + n > self.buf.size:
            raise ConversionError(f"{self.path}: ran out of weights reading {what} (need {n}, have {self.buf.size - self.pos})")
        out = self.buf[self.pos : self.pos + n]
        self.pos += n
        return out.copy()


def convert(cfg_path, weights_path):
    sections = parse_cfg(cfg_path)
    net = sections[0][1]
    width, height, channels = int(net.get("width", 416)), int(net.get("height", 416)), int(net.get("channels", 3))
    w = Weights(weights_path)
    nodes, inits, heads = [], [], []
    names, shapes = [], []  # per layer: output name and (c, h, w)
    cur, shape = "images", (channels, height, width)

    def init(name, arr):
        inits.append(numpy_helper.from_array(arr if arr.dtype == np.int64 else arr.astype(np.float32), name))
        return name

    for i, (kind, p) in enumerate(sections[1:]):
        out = f"l{i}_{kind}"
        if kind == "convolutional":
            filters, size, stride = int(p["filters"]), int(p["size"]), int(p.get("stride", 1))
            pad = size // 2 if int(p.get("pad", 0)) else int(p.get("padding", 0))
            c, h, wd = shape
            bn = int(p.get("batch_normalize", 0))
            bias = w.take(filters, f"layer {i} biases")
            if bn:
                scale = w.take(filters, f"layer {i} scales")
                mean = w.take(filters, f"layer {i} means")
                var = w.take(filters, f"layer {i} variances")
            kernel = w.take(filters * c * size * size, f"layer {i} kernel").reshape(filters, c, size, size)
            if bn:
                k = scale / np.sqrt(var + 1e-6)
                kernel = kernel * k[:, None, None, None]
                bias = bias - mean * k
            conv_out = out if p.get("activation", "linear") == "linear" else out + "_pre"
            nodes.append(helper.make_node("Conv", [cur, init(out + "_w", kernel), init(out + "_b", bias)], [conv_out],
                                          kernel_shape=[size, size], strides=[stride, stride], pads=[pad] * 4))
            act = p.get("activation", "linear")
            if act == "leaky":
                nodes.append(helper.make_node("LeakyRelu", [conv_out], [out], alpha=0.1))
            elif act != "linear":
                raise ConversionError(f"{cfg_path}: layer {i}: activation {act!r} is not supported (leaky, linear)")
            shape = (filters, (h + 2 * pad - size) // stride + 1, (wd + 2 * pad - size) // stride + 1)
        elif kind == "maxpool":
            size, stride = int(p["size"]), int(p.get("stride", 1))
            extra = int(p.get("padding", size - 1))
            c, h, wd = shape
            nodes.append(helper.make_node("MaxPool", [cur], [out], kernel_shape=[size, size], strides=[stride, stride],
                                          pads=[extra // 2, extra // 2, extra - extra // 2, extra - extra // 2]))
            shape = (c, (h + extra - size) // stride + 1, (wd + extra - size) // stride + 1)
        elif kind == "upsample":
            s = int(p.get("stride", 2))
            nodes.append(helper.make_node("Resize", [cur, "", init(out + "_scales", np.array([1, 1, s, s], np.float32))], [out],
                                          mode="nearest", coordinate_transformation_mode="asymmetric", nearest_mode="floor"))
            shape = (shape[0], shape[1] * s, shape[2] * s)
        elif kind == "route":
            idx = [int(x) for x in p["layers"].split(",")]
            idx = [x if x >= 0 else i + x for x in idx]
            if any(x < 0 or x >= i for x in idx):
                raise ConversionError(f"{cfg_path}: layer {i}: route to a layer that does not exist: {p['layers']}")
            if len(idx) == 1:
                out, shape = names[idx[0]], shapes[idx[0]]
            else:
                nodes.append(helper.make_node("Concat", [names[x] for x in idx], [out], axis=1))
                shape = (sum(shapes[x][0] for x in idx), shapes[idx[0]][1], shapes[idx[0]][2])
        elif kind == "yolo":
            mask = [int(x) for x in p["mask"].split(",")]
            anchors = np.array([float(x) for x in p["anchors"].split(",")], np.float32).reshape(-1, 2)[mask]
            classes = int(p["classes"])
            heads.append(decode_head(nodes, init, cur, shape, anchors, classes, width, height, out))
            out = cur  # a yolo layer passes its input on
        else:
            raise ConversionError(f"{cfg_path}: layer {i}: section [{kind}] is not supported")
        names.append(out)
        shapes.append(shape)
        cur = out
    if w.pos != w.buf.size:
        raise ConversionError(f"{weights_path}: {w.buf.size - w.pos} weights left over: cfg and weights do not match")
    if not heads:
        raise ConversionError(f"{cfg_path}: no [yolo] layer")
    classes = int([p for k, p in sections if k == "yolo"][0]["classes"])
    nodes.append(helper.make_node("Concat", heads, ["output"], axis=1))
    rows = sum(shapes[i][1] * shapes[i][2] * 3 for i, (k, _) in enumerate(sections[1:]) if k == "yolo")
    graph = helper.make_graph(
        nodes, "darknet",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, channels, height, width])],
        [helper.make_tensor_value_info("output", TensorProto.FLOAT, [1, rows, 5 + classes])],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="leaseway-darknet2onnx")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def decode_head(nodes, init, x, shape, anchors, classes, width, height, name):
    """[1, A*(5+C), H, W] raw -> [1, H*W*A, 5+C] decoded, cell-major then anchor."""
    _, h, w = shape
    a = len(anchors)
    n = 5 + classes
    r = lambda s: f"{name}_{s}"
    nodes.append(helper.make_node("Reshape", [x, init(r("s1"), np.array([1, a, n, h, w], np.int64))], [r("r")]))
    nodes.append(helper.make_node("Transpose", [r("r")], [r("t")], perm=[0, 3, 4, 1, 2]))  # [1, h, w, a, n]
    nodes.append(helper.make_node("Reshape", [r("t"), init(r("s2"), np.array([1, h * w * a, n], np.int64))], [r("flat")]))
    nodes.append(helper.make_node("Split", [r("flat"), init(r("split"), np.array([2, 2, n - 4], np.int64))], [r("xy"), r("wh"), r("rest")], axis=2))
    gy, gx = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    grid = np.stack([gx, gy], -1).reshape(h, w, 1, 2).repeat(a, 2).reshape(1, h * w * a, 2)
    stride = np.array([width / w, height / h], np.float32)
    anchor = np.tile(anchors, (h * w, 1)).reshape(1, h * w * a, 2)
    nodes.append(helper.make_node("Sigmoid", [r("xy")], [r("sxy")]))
    nodes.append(helper.make_node("Add", [r("sxy"), init(r("grid"), grid.astype(np.float32))], [r("gxy")]))
    nodes.append(helper.make_node("Mul", [r("gxy"), init(r("stride"), stride)], [r("pxy")]))
    nodes.append(helper.make_node("Exp", [r("wh")], [r("ewh")]))
    nodes.append(helper.make_node("Mul", [r("ewh"), init(r("anchor"), anchor)], [r("pwh")]))
    nodes.append(helper.make_node("Sigmoid", [r("rest")], [r("srest")]))
    nodes.append(helper.make_node("Concat", [r("pxy"), r("pwh"), r("srest")], [r("out")], axis=2))
    return r("out")


def main(argv):
    if len(argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        model = convert(argv[1], argv[2])
    except (ConversionError, OSError, KeyError, ValueError) as e:
        print(f"darknet2onnx: {e}", file=sys.stderr)
        return 1
    onnx.save(model, argv[3])
    print(f"darknet2onnx: wrote {argv[3]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
