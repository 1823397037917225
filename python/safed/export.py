"""Export a PyTorch dynamics model to a safed model bundle (model.json format safed-model/3).

:func:`export_bundle` writes a folder that ``safed model inspect DIR`` loads:

- ``f.safetensors``: the network ``f`` (dynamics kind ``network_f_constant_g``), in the
  safed-mlp/1 layout below;
- ``g.safetensors``: tensor ``g``, the constant input matrix (nx x nu);
- ``w.safetensors``: the disturbance bound, tensor ``b`` (kind ``constant``) or a network
  (kind ``network``, on ``[x; u]`` or on the coordinates ``disturbance_inputs`` selects);
- ``metric.safetensors``: tensor ``W``, the constant dual metric (kind ``constant``);
- ``model.json`` last, naming the min-norm controller and the sha256 of every file above.

Networks (the safed-mlp/1 layout, as the C++ ``Mlp`` reads it): an ``nn.Sequential`` of
``nn.Linear`` modules, each followed by at most one activation module (``nn.ReLU``,
``nn.Tanh`` or ``nn.Softplus(beta=1, threshold=20)``), with ``nn.Identity`` modules allowed
anywhere. The file holds the tensors ``"<i>.weight"`` (out x in) and ``"<i>.bias"`` (out) at
the Sequential index ``i`` of each Linear (the keys of the module's ``state_dict``), in
float64, and the metadata key ``safed_architecture``: the JSON ``{"format": "safed-mlp/1",
"input_dim": d, "layers": [{"index": i, "out": o, "activation": a}, ...]}`` with ``a`` one of
``relu``, ``tanh``, ``softplus``, ``identity`` (no activation module).

A network may also be given without torch as a pair ``(state_dict, activations)``: a mapping
with exactly the keys ``"<i>.weight"`` and ``"<i>.bias"`` for increasing integers ``i`` (what
``nn.Sequential.state_dict()`` returns), values array-likes (numpy arrays, torch tensors,
lists), and a list with one activation name per Linear, in index order. A Linear followed
directly by the next one (consecutive indices) has no activation module, so its activation
must be ``identity``.
"""

import json
import math
import numbers
import os
import re
import sys

import numpy as np

from . import Error, __version__
from .safetensors import _to_float64, _write_atomic, load_file, save_file

__all__ = [
    "ACTIVATIONS",
    "MLP_FORMAT",
    "MODEL_FORMAT",
    "SYSTEM_FORMAT",
    "export_bundle",
    "mlp_forward",
    "read_mlp",
    "validate_system",
]

MODEL_FORMAT = "safed-model/3"
SYSTEM_FORMAT = "safed-system/1"
MLP_FORMAT = "safed-mlp/1"
ARCHITECTURE_KEY = "safed_architecture"
ACTIVATIONS = ("identity", "relu", "tanh", "softplus")
SOFTPLUS_THRESHOLD = 20.0  # PyTorch's default, the only one the C++ Mlp implements

# The component files, named as the C++ writer (WriteModelBundle) names them.
F_FILE = "f.safetensors"
G_FILE = "g.safetensors"
W_FILE = "w.safetensors"
METRIC_FILE = "metric.safetensors"
BUNDLE_FILES = ("model.json", F_FILE, G_FILE, W_FILE, METRIC_FILE)

_KEY = re.compile(r"(0|[1-9][0-9]*)\.(weight|bias)", re.ASCII)
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*", re.ASCII)


# ------------------------------------------------------------------ small helpers
def _torch():
    """The torch module if it was imported (an nn.Module cannot exist otherwise)."""
    return sys.modules.get("torch")


def _is_int(v):
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_real(v):
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _fmt(value):
    """A short rendering of a value for an error message."""
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def _array(value, what):
    """`value` as a float64 numpy array (a torch tensor, numpy array or nested lists)."""
    if value is None:
        raise Error("%s is missing (None)" % what)
    return _to_float64(value, what)


def _first_non_finite(a):
    bad = np.argwhere(~np.isfinite(a))
    if bad.size == 0:
        return None
    index = tuple(int(i) for i in bad[0])
    return index, a[index]


def _check_finite(a, what):
    hit = _first_non_finite(a)
    if hit is not None:
        index, v = hit
        raise Error("%s has a non-finite value %r at %s" % (what, float(v), list(index)))


def _number(value, what):
    """A real number (Python, numpy or a 0-dimensional array or tensor) as a float."""
    if hasattr(value, "shape") and hasattr(value, "item") and not isinstance(value, numbers.Number):
        if tuple(value.shape) != ():
            raise Error("%s %s is not a number (shape %s)" % (what, _fmt(value), list(value.shape)))
        value = value.item()
    if not _is_real(value):
        raise Error("%s %s is not a number" % (what, _fmt(value)))
    return float(value)


def _matrix_tensor(m):
    """As the C++ MatrixTensor: an n x 1 matrix is stored as a vector of shape [n]."""
    return m[:, 0].copy() if m.shape[1] == 1 else m


# ------------------------------------------------------------------ networks
class _Layer(object):
    __slots__ = ("index", "weight", "bias", "activation")

    def __init__(self, index, weight, bias, activation="identity"):
        self.index, self.weight, self.bias, self.activation = index, weight, bias, activation


def _is_network(obj):
    torch = _torch()
    if torch is not None and isinstance(obj, torch.nn.Module):
        return True
    return (
        isinstance(obj, (tuple, list))
        and len(obj) == 2
        and hasattr(obj[0], "keys")
        and not isinstance(obj[1], (str, bytes))
    )


def _layers_from_sequential(seq, what):
    torch = _torch()
    nn = torch.nn
    if type(seq) is not nn.Sequential:
        raise Error(
            "%s: a torch module of type %s is not an nn.Sequential (wrap its layers in "
            "nn.Sequential(...) if it is a plain stack of Linear and activation modules)"
            % (what, type(seq).__name__)
        )
    modules = list(seq._modules.items())  # not named_children(): a reused module counts twice
    if seq._forward_hooks or seq._forward_pre_hooks:
        raise Error("%s: the Sequential has forward hooks, which the bundle cannot store" % what)
    layers = []
    hooked = []  # refused after the state_dict check, whose message says more (weight_norm)
    activated = False  # the last Linear already has its activation module
    for position, (name, m) in enumerate(modules):
        where = "%s: module %s" % (what, name)
        if name != str(position):
            raise Error(
                "%s: module name '%s' at position %d is not its nn.Sequential index '%d'; "
                "the safed-mlp/1 layout names tensors by index (build the Sequential from a "
                "list of modules, not an OrderedDict)" % (what, name, position, position)
            )
        if m is None:
            raise Error("%s is None" % where)
        if getattr(m, "_forward_hooks", None) or getattr(m, "_forward_pre_hooks", None):
            hooked.append("%s (%s)" % (where, _fmt(m)))
        kind = type(m)
        if kind is nn.Linear:
            if m.bias is None:
                raise Error(
                    "%s (%s) has no bias; the safed-mlp/1 layout needs '%s.bias' (use "
                    "bias=True, zero-initialised if the bias is not wanted)" % (where, _fmt(m), name)
                )
            weight = _array(m.weight, "%s: tensor '%s.weight'" % (what, name))
            bias = _array(m.bias, "%s: tensor '%s.bias'" % (what, name))
            layers.append(_Layer(position, weight, bias))
            activated = False
        elif kind is nn.Identity:
            continue
        elif kind in (nn.ReLU, nn.Tanh, nn.Softplus):
            if kind is nn.Softplus and not (m.beta == 1 and m.threshold == SOFTPLUS_THRESHOLD):
                raise Error(
                    "%s (%s): only Softplus(beta=1, threshold=20) is supported, got beta=%r, "
                    "threshold=%r" % (where, _fmt(m), m.beta, m.threshold)
                )
            if not layers:
                raise Error("%s (%s) comes before the first Linear" % (where, _fmt(m)))
            if activated:
                raise Error(
                    "%s (%s) is a second activation after the Linear at index %d (at most one "
                    "per Linear)" % (where, _fmt(m), layers[-1].index)
                )
            layers[-1].activation = {nn.ReLU: "relu", nn.Tanh: "tanh", nn.Softplus: "softplus"}[kind]
            activated = True
        else:
            raise Error(
                "%s (%s) is not supported; supported modules: Linear, ReLU, Tanh, "
                "Softplus(beta=1, threshold=20), Identity" % (where, _fmt(m))
            )
    if not layers:
        raise Error("%s: the Sequential holds no Linear module" % what)
    expected = set()
    for layer in layers:
        expected.update(("%d.weight" % layer.index, "%d.bias" % layer.index))
    for key in seq.state_dict().keys():
        if key not in expected:
            raise Error(
                "%s: state_dict key '%s' does not match the safed-mlp/1 layout (expected only "
                "'<i>.weight' and '<i>.bias' of each Linear)" % (what, key)
            )
    if hooked:
        raise Error("%s has forward hooks, which the bundle cannot store" % hooked[0])
    return layers


def _layers_from_state_dict(state_dict, activations, what):
    tensors = {}
    for key in state_dict.keys():
        if not isinstance(key, str) or not _KEY.fullmatch(key):
            raise Error(
                "%s: state_dict key %s does not match '<i>.weight' or '<i>.bias' (the keys of "
                "an nn.Sequential of Linear and activation modules; strip any prefix such as "
                "'model.')" % (what, _fmt(key))
            )
        index, part = key.split(".")
        tensors.setdefault(int(index), {})[part] = state_dict[key]
    if not tensors:
        raise Error("%s: the state_dict is empty" % what)
    indices = sorted(tensors)
    for index in indices:
        for part in ("weight", "bias"):
            if part not in tensors[index]:
                raise Error(
                    "%s: state_dict has '%d.%s' but no '%d.%s'"
                    % (what, index, "bias" if part == "weight" else "weight", index, part)
                )
    try:
        activations = list(activations)
    except TypeError:
        raise Error("%s: activations %s is not a list of names" % (what, _fmt(activations))) from None
    if len(activations) != len(indices):
        raise Error(
            "%s: %d activations %s for %d Linear layers (indices %s)"
            % (what, len(activations), _fmt(activations), len(indices), indices)
        )
    layers = []
    for k, (index, activation) in enumerate(zip(indices, activations)):
        if activation is None:
            activation = "identity"
        if not isinstance(activation, str) or activation not in ACTIVATIONS:
            raise Error(
                "%s: activation %s of layer %d is not supported (supported: %s; softplus "
                "means beta 1, threshold 20)" % (what, _fmt(activation), index, ", ".join(ACTIVATIONS))
            )
        if activation != "identity" and k + 1 < len(indices) and indices[k + 1] == index + 1:
            raise Error(
                "%s: activation '%s' of layer %d, but the next Linear is at index %d, so no "
                "activation module sits between them (the activation must be 'identity')"
                % (what, activation, index, index + 1)
            )
        weight = _array(tensors[index]["weight"], "%s: tensor '%d.weight'" % (what, index))
        bias = _array(tensors[index]["bias"], "%s: tensor '%d.bias'" % (what, index))
        layers.append(_Layer(index, weight, bias, activation))
    return layers


def _network_layers(net, what, in_dim, out_dim, in_name):
    """The checked layers of `net` (an nn.Sequential or a (state_dict, activations) pair)."""
    torch = _torch()
    if torch is not None and isinstance(net, torch.nn.Module):
        layers = _layers_from_sequential(net, what)
    elif _is_network(net):
        layers = _layers_from_state_dict(net[0], net[1], what)
    elif hasattr(net, "keys"):
        raise Error(
            "%s: a state_dict alone does not say the activations; pass the pair "
            "(state_dict, activations)" % what
        )
    else:
        raise Error(
            "%s must be a torch.nn.Sequential or a pair (state_dict, activations), got %s"
            % (what, type(net).__name__)
        )
    previous = None
    for layer in layers:
        wname = "%s: tensor '%d.weight'" % (what, layer.index)
        bname = "%s: tensor '%d.bias'" % (what, layer.index)
        if layer.weight.ndim != 2 or 0 in layer.weight.shape:
            raise Error("%s has shape %s, not a non-empty out x in matrix" % (wname, list(layer.weight.shape)))
        if layer.bias.shape != (layer.weight.shape[0],):
            raise Error(
                "%s has shape %s, the weight has %d rows"
                % (bname, list(layer.bias.shape), layer.weight.shape[0])
            )
        if previous is not None and layer.weight.shape[1] != previous.weight.shape[0]:
            raise Error(
                "%s has %d columns, the previous Linear (index %d) outputs %d"
                % (wname, layer.weight.shape[1], previous.index, previous.weight.shape[0])
            )
        _check_finite(layer.weight, wname)
        _check_finite(layer.bias, bname)
        previous = layer
    if layers[0].weight.shape[1] != in_dim:
        raise Error(
            "%s: the first Linear (index %d) takes %d inputs, %s has %d"
            % (what, layers[0].index, layers[0].weight.shape[1], in_name, in_dim)
        )
    if layers[-1].weight.shape[0] != out_dim:
        raise Error(
            "%s: the last Linear (index %d) outputs %d values, %s must output nx = %d"
            % (what, layers[-1].index, layers[-1].weight.shape[0], what, out_dim)
        )
    return layers


def _mlp_tensors(layers):
    """The safed-mlp/1 tensors and metadata of checked layers."""
    tensors = {}
    specs = []
    for layer in layers:
        tensors["%d.weight" % layer.index] = layer.weight
        tensors["%d.bias" % layer.index] = layer.bias
        specs.append(
            {"index": layer.index, "out": int(layer.weight.shape[0]), "activation": layer.activation}
        )
    arch = {"format": MLP_FORMAT, "input_dim": int(layers[0].weight.shape[1]), "layers": specs}
    return tensors, {ARCHITECTURE_KEY: json.dumps(arch, sort_keys=True, separators=(",", ":"))}


def read_mlp(path):
    """Reads a safed-mlp/1 safetensors file with the C++ reader's checks.

    Returns a list of dicts ``{"index", "weight", "bias", "activation"}``, one per Linear
    (weights as float64 numpy arrays), for :func:`mlp_forward`. `path` may also be a
    ``(tensors, metadata)`` pair as :func:`safed.safetensors.load_file` returns it.
    """
    if isinstance(path, tuple):
        tensors, metadata = path
        source = "network"
    else:
        source = os.fspath(path)
        tensors, metadata = load_file(source)
    where = "%s: %s" % (source, ARCHITECTURE_KEY)
    if ARCHITECTURE_KEY not in metadata:
        raise Error("%s: no '%s' in __metadata__" % (source, ARCHITECTURE_KEY))
    try:
        arch = json.loads(metadata[ARCHITECTURE_KEY])
    except ValueError as e:
        raise Error("%s: architecture is not valid JSON (%s)" % (source, e)) from None

    def size(v):
        return isinstance(v, int) and not isinstance(v, bool) and v >= 0

    if (
        not isinstance(arch, dict)
        or arch.get("format") != MLP_FORMAT
        or not size(arch.get("input_dim"))
        or not isinstance(arch.get("layers"), list)
        or not arch["layers"]
    ):
        raise Error(
            '%s: architecture must be {"format": "%s", "input_dim": d, "layers": [...]}'
            % (where, MLP_FORMAT)
        )
    layers = []
    width = arch["input_dim"]
    last = -1
    for spec in arch["layers"]:
        if (
            not isinstance(spec, dict)
            or not size(spec.get("index"))
            or not size(spec.get("out"))
            or not isinstance(spec.get("activation"), str)
        ):
            raise Error("%s: layer entry %s needs index, out, activation" % (where, json.dumps(spec)))
        index, out = spec["index"], spec["out"]
        if index <= last:
            raise Error("%s: layer indices must increase" % where)
        last = index
        wname, bname = "%d.weight" % index, "%d.bias" % index
        for name in (wname, bname):
            if name not in tensors:
                raise Error(
                    "%s: architecture names layer %d but tensor '%s' is missing" % (source, index, name)
                )
        if tensors[wname].shape != (out, width):
            raise Error("%s: tensor '%s' has the wrong shape for %d x %d" % (source, wname, out, width))
        if tensors[bname].shape != (out,):
            raise Error("%s: tensor '%s' has the wrong shape for %d" % (source, bname, out))
        if spec["activation"] not in ACTIVATIONS:
            raise Error(
                "%s: layer %d: unknown activation '%s' (known: %s)"
                % (where, index, spec["activation"], ", ".join(ACTIVATIONS))
            )
        if out == 0 or width == 0:
            raise Error("%s: layer %d: empty weight" % (source, index))
        _check_finite(tensors[wname], "%s: tensor '%s'" % (source, wname))
        _check_finite(tensors[bname], "%s: tensor '%s'" % (source, bname))
        layers.append(
            {"index": index, "weight": tensors[wname], "bias": tensors[bname],
             "activation": spec["activation"]}
        )
        width = out
    if 2 * len(layers) != len(tensors):
        raise Error(
            "%s: file has %d tensors the architecture does not name"
            % (source, len(tensors) - 2 * len(layers))
        )
    return layers


def _activate(activation, z):
    if activation == "relu":
        return np.where(z > 0.0, z, 0.0)
    if activation == "tanh":
        return np.tanh(z)
    if activation == "softplus":
        return np.where(z > SOFTPLUS_THRESHOLD, z, np.log1p(np.exp(np.minimum(z, SOFTPLUS_THRESHOLD))))
    return z


def mlp_forward(layers, x):
    """The network of :func:`read_mlp` at `x` (shape (d,) or (N, d)), in float64, as the C++
    ``Mlp::Forward`` computes it: ``a_k = act_k(W_k a_{k-1} + b_k)``."""
    a = np.asarray(x, dtype=np.float64)
    for layer in layers:
        a = _activate(layer["activation"], a @ layer["weight"].T + layer["bias"])
    return a


# ------------------------------------------------------------------ system description
def _system_fail(path, problem):
    raise Error("system: field '%s': %s" % (path, problem))


def _members(obj, path, required, optional=()):
    if not isinstance(obj, dict):
        _system_fail(path or "(root)", "must be a JSON object, got %s" % type(obj).__name__)
    for key in obj:
        if key not in required and key not in optional:
            _system_fail((path + "." if path else "") + str(key), "unknown member")
    for key in required:
        if key not in obj:
            _system_fail((path + "." if path else "") + key, "missing member")


def _numbers(value, path, size):
    if hasattr(value, "tolist") and not isinstance(value, (list, tuple)):
        value = value.tolist()  # numpy arrays, torch tensors
    if not isinstance(value, (list, tuple)):
        _system_fail(path, "must be an array of numbers, got %s" % _fmt(value))
    if len(value) != size:
        _system_fail(path, "has %d entries, expected %d" % (len(value), size))
    out = []
    for i, v in enumerate(value):
        if not _is_real(v):
            _system_fail("%s[%d]" % (path, i), "must be a number, got %s" % _fmt(v))
        if not math.isfinite(float(v)):
            _system_fail("%s[%d]" % (path, i), "must be finite, got %r" % float(v))
        out.append(float(v))
    return out


def _read_json_file(path):
    def no_duplicates(pairs):
        out = {}
        for k, v in pairs:
            if k in out:
                raise Error("%s: member '%s' appears twice" % (path, k))
            out[k] = v
        return out

    def no_constant(name):
        raise Error("%s: the non-JSON literal %s" % (path, name))

    try:
        with open(path, "r", encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise Error("cannot read the system description %s (%s)" % (path, e)) from None
    try:
        return json.loads(text, object_pairs_hook=no_duplicates, parse_constant=no_constant)
    except Error:
        raise
    except ValueError as e:
        raise Error("%s is not valid JSON (%s)" % (path, e)) from None


def validate_system(system):
    """Checks a safed-system/1 description (a dict, or the path of a system.json) with the
    C++ rules (docs/formats.md) and returns it in the form the C++ writer gives it (numbers
    as floats, ``angle`` only where true, ``position_indices`` only when given)."""
    if isinstance(system, (str, bytes, os.PathLike)):
        system = _read_json_file(os.fsdecode(system))
    _members(
        system, "",
        ("format", "name", "states", "inputs", "data_domain", "input_set"),
        ("position_indices",),
    )
    if system["format"] != SYSTEM_FORMAT:
        _system_fail("format", "format %s is not '%s'" % (_fmt(system["format"]), SYSTEM_FORMAT))
    name = system["name"]
    if not isinstance(name, str) or not _IDENTIFIER.fullmatch(name):
        _system_fail("name", "name %s is not an identifier" % _fmt(name))

    columns = {"traj", "t"}  # the rollout columns of a dataset

    def variables(key, states):
        items = system[key]
        if not isinstance(items, (list, tuple)):
            _system_fail(key, "must be an array of objects")
        if not items:
            _system_fail(key, "must list at least one %s" % ("state" if states else "input"))
        out = []
        for i, v in enumerate(items):
            at = "%s[%d]" % (key, i)
            _members(v, at, ("name", "unit"), ("angle",) if states else ())
            vname, unit = v["name"], v["unit"]
            if not isinstance(vname, str):
                _system_fail(at + ".name", "must be a string, got %s" % _fmt(vname))
            if not isinstance(unit, str):
                _system_fail(at + ".unit", "must be a string, got %s" % _fmt(unit))
            if not _IDENTIFIER.fullmatch(vname):
                _system_fail(at + ".name", "name %s is not an identifier ([A-Za-z_][A-Za-z0-9_]*)" % _fmt(vname))
            if vname in columns:
                _system_fail(
                    at + ".name",
                    "the dataset column '%s' would appear twice (names must be distinct, not "
                    "'traj' or 't', and not 'xdot_' plus a state's name)" % vname,
                )
            columns.add(vname)
            if not unit:
                _system_fail(at + ".unit", "'%s' has an empty unit" % vname)
            entry = {"name": vname, "unit": unit}
            if states and "angle" in v:
                if not isinstance(v["angle"], bool):
                    _system_fail(at + ".angle", "must be true or false, got %s" % _fmt(v["angle"]))
                if v["angle"]:
                    entry["angle"] = True
            out.append(entry)
        return out

    states = variables("states", True)
    inputs = variables("inputs", False)
    for i, s in enumerate(states):
        if "xdot_" + s["name"] in columns:
            _system_fail("states[%d].name" % i, "the dataset column 'xdot_%s' would appear twice" % s["name"])
        columns.add("xdot_" + s["name"])

    def box(key, variables_):
        _members(system[key], key, ("lower", "upper"))
        lower = _numbers(system[key]["lower"], key + ".lower", len(variables_))
        upper = _numbers(system[key]["upper"], key + ".upper", len(variables_))
        for lo, hi, v in zip(lower, upper, variables_):
            if not lo < hi:
                _system_fail(key, "lower %r is not below upper %r for '%s'" % (lo, hi, v["name"]))
            if v.get("angle") and (lo < -math.pi or hi > math.pi):
                _system_fail(
                    key, "the angle '%s' must stay within [-pi, pi], got [%r, %r]" % (v["name"], lo, hi)
                )
        return {"lower": lower, "upper": upper}

    out = {
        "format": SYSTEM_FORMAT,
        "name": name,
        "states": states,
        "inputs": inputs,
        "data_domain": box("data_domain", states),
        "input_set": box("input_set", inputs),
    }
    if "position_indices" in system:
        pos = system["position_indices"]
        if hasattr(pos, "tolist") and not isinstance(pos, (list, tuple)):
            pos = pos.tolist()
        if not isinstance(pos, (list, tuple)) or not all(_is_int(i) for i in pos):
            _system_fail("position_indices", "must be an array of integers, got %s" % _fmt(pos))
        if not pos:
            _system_fail("position_indices", "must list 1 to 3 states (or be absent)")
        if len(pos) > 3:
            _system_fail("position_indices", "at most 3 position states, got %d" % len(pos))
        seen = set()
        for i in pos:
            i = int(i)
            if i < 0 or i >= len(states) or i in seen or states[i].get("angle"):
                _system_fail(
                    "position_indices",
                    "position index %d is not a distinct, non-angle state index in [0, %d)"
                    % (i, len(states)),
                )
            seen.add(i)
        out["position_indices"] = [int(i) for i in pos]
    return out


# ------------------------------------------------------------------ other members
def _disturbance_inputs(inputs, nx, nu):
    """The checked selection of [x; u] coordinates, or None for all of them."""
    if inputs is None:
        return None
    if hasattr(inputs, "tolist") and not isinstance(inputs, (list, tuple)):
        inputs = inputs.tolist()
    rule = (
        "disturbance_inputs must be a non-empty list of strictly increasing integers in "
        "[0, nx + nu = %d)" % (nx + nu)
    )
    if not isinstance(inputs, (list, tuple)) or not inputs:
        raise Error("%s, got %s" % (rule, _fmt(inputs)))
    out = []
    for position, i in enumerate(inputs):
        if not _is_int(i) or i < 0 or i >= nx + nu or (out and i <= out[-1]):
            raise Error("%s, got %s at position %d" % (rule, _fmt(i), position))
        out.append(int(i))
    return None if out == list(range(nx + nu)) else out  # all of [x; u]: no "inputs"


def _region(region, what, dim):
    if not isinstance(region, dict):
        raise Error("%s must be a region object, got %s" % (what, _fmt(region)))
    kind = region.get("kind")

    def vector(key):
        value = region[key]
        if hasattr(value, "tolist") and not isinstance(value, (list, tuple)):
            value = value.tolist()
        if (
            not isinstance(value, (list, tuple))
            or len(value) != dim
            or not all(_is_real(v) and math.isfinite(float(v)) for v in value)
        ):
            raise Error("%s.%s must be %d finite numbers, got %s" % (what, key, dim, _fmt(value)))
        return [float(v) for v in value]

    if kind == "box":
        if set(region) != {"kind", "lower", "upper"}:
            raise Error("%s: a box has exactly kind, lower, upper, got %s" % (what, sorted(region)))
        lower, upper = vector("lower"), vector("upper")
        for i, (lo, hi) in enumerate(zip(lower, upper)):
            if lo > hi:
                raise Error("%s: lower %r is above upper %r at %d" % (what, lo, hi, i))
        return {"kind": "box", "lower": lower, "upper": upper}
    if kind == "ball_union":
        if set(region) != {"kind", "radius", "centers"}:
            raise Error(
                "%s: a ball_union has exactly kind, radius, centers, got %s" % (what, sorted(region))
            )
        radius = region["radius"]
        if not _is_real(radius) or not (float(radius) > 0) or not math.isfinite(float(radius)):
            raise Error("%s.radius must be a positive finite number, got %s" % (what, _fmt(radius)))
        centers = _array(region["centers"], what + ".centers")
        if centers.ndim != 2 or centers.shape[0] == 0 or centers.shape[1] != dim:
            raise Error(
                "%s.centers must be N >= 1 rows of %d numbers, has shape %s"
                % (what, dim, list(centers.shape))
            )
        _check_finite(centers, what + ".centers")
        return {"kind": "ball_union", "radius": float(radius), "centers": centers.tolist()}
    raise Error("%s: kind %s is not 'box' or 'ball_union'" % (what, _fmt(kind)))


def _json_value(value, what):
    """`value` as plain JSON data (numpy scalars and arrays converted), or Error."""
    def default(o):
        if hasattr(o, "tolist"):
            return o.tolist()
        raise TypeError("%s is not JSON data" % type(o).__name__)

    try:
        return json.loads(json.dumps(value, allow_nan=False, default=default, sort_keys=True))
    except (TypeError, ValueError) as e:
        raise Error("%s cannot be written as JSON (%s)" % (what, e)) from None


def _default_provenance():
    prov = {"tool": "safed.export_bundle", "safed_python": __version__, "numpy": np.__version__}
    torch = _torch()
    if torch is not None:
        prov["torch"] = str(torch.__version__)
    return prov


def _metric(metric_w, nx):
    w = _array(metric_w, "metric_w")
    if w.shape != (nx, nx):
        raise Error("metric_w has shape %s, must be nx x nx = %d x %d" % (list(w.shape), nx, nx))
    _check_finite(w, "metric_w")
    # The C++ ConstantMetric's rules: symmetric to 1e-12 relative, positive definite.
    asym = float(np.max(np.abs(w - w.T)))
    if asym > 1e-12 * max(1.0, float(np.max(np.abs(w)))):
        raise Error("metric_w is not symmetric (largest |W - W^T| = %r)" % asym)
    smallest = float(np.linalg.eigvalsh(0.5 * (w + w.T))[0])
    if not smallest > 0:
        raise Error("metric_w is not positive definite (smallest eigenvalue %r)" % smallest)
    try:
        np.linalg.cholesky(0.5 * (w + w.T))
    except np.linalg.LinAlgError:
        raise Error(
            "metric_w is not numerically positive definite (Cholesky fails; smallest "
            "eigenvalue %r)" % smallest
        ) from None
    return w


# ------------------------------------------------------------------ the bundle
def export_bundle(out_dir, system, f, g, disturbance, metric_w, lambda_, *,
                  disturbance_inputs=None, domain=None, provenance=None):
    """Writes a safed-model/3 bundle to `out_dir` and returns its model.json as a dict.

    out_dir: the bundle folder; created if missing. It may already hold a bundle written
        here (its files are replaced) but no other files, since a bundle folder holds only
        model.json and its component files.
    system: the safed-system/1 description, a dict or the path of a system.json. Its states
        and inputs give nx and nu (1 <= nu <= nx).
    f: the drift network x (nx) -> f(x) (nx): an nn.Sequential of Linear and
        ReLU/Tanh/Softplus(beta=1, threshold=20)/Identity modules, or a pair
        (state_dict, activations) (see the module's documentation).
    g: the constant input matrix, nx x nu (numpy array, torch tensor or nested lists);
        dynamics kind network_f_constant_g, xdot = f(x) + g u.
    disturbance: the bound w(x, u) >= 0: a vector of nx finite values >= 0 (kind
        "constant"), or a network as `f` whose output activation is relu or softplus (kind
        "network") mapping [x; u] (nx + nu values) or, with `disturbance_inputs`, the
        selected coordinates of [x; u] to nx values.
    metric_w: the constant dual metric W (nx x nx, symmetric positive definite); metric
        kind "constant". A constant metric satisfies the orthogonality condition by
        construction, so g is not required to be [0; G2].
    lambda_: the contraction rate (1/s), a finite number > 0.
    disturbance_inputs: indices into [x; u], strictly increasing (network disturbance
        only). A selection of all nx + nu coordinates is stored as no selection.
    domain: optional trusted domain {"x": region, "u": region}, each region
        {"kind": "box", "lower": [...], "upper": [...]} or
        {"kind": "ball_union", "radius": r, "centers": [[...], ...]} of dimension nx, nu.
    provenance: optional free-form JSON object (training data digests, seeds, ...);
        default: the exporting tool's name and versions.

    The controller is the min-norm one ({"kind": "min_norm"}). Every input is checked
    before anything is written; a refused one raises safed.Error naming it.
    """
    sysd = validate_system(system)
    nx, nu = len(sysd["states"]), len(sysd["inputs"])
    if nu > nx:
        raise Error("system has nu = %d inputs for nx = %d states (need 1 <= nu <= nx)" % (nu, nx))

    f_layers = _network_layers(f, "f", nx, nx, "x (nx)")

    gm = _array(g, "g")
    if gm.shape != (nx, nu):
        raise Error("g has shape %s, must be nx x nu = %d x %d" % (list(gm.shape), nx, nu))
    _check_finite(gm, "g")

    selection = None
    if _is_network(disturbance) or hasattr(disturbance, "keys"):
        selection = _disturbance_inputs(disturbance_inputs, nx, nu)
        in_dim = nx + nu if selection is None else len(selection)
        in_name = (
            "[x; u] (nx + nu)" if selection is None else "the selected disturbance_inputs"
        )
        w_layers = _network_layers(disturbance, "disturbance", in_dim, nx, in_name)
        if w_layers[-1].activation not in ("relu", "softplus"):
            raise Error(
                "disturbance: the output activation is '%s'; it must be relu or softplus so "
                "that w >= 0 (add nn.ReLU() or nn.Softplus() after the last Linear)"
                % w_layers[-1].activation
            )
        w_spec = {"kind": "network", "file": W_FILE}
        if selection is not None:
            w_spec["inputs"] = selection
        w_tensors, w_meta = _mlp_tensors(w_layers)
    else:
        if disturbance_inputs is not None:
            raise Error(
                "disturbance_inputs %s are for a network disturbance only; the disturbance "
                "is a constant vector" % _fmt(disturbance_inputs)
            )
        b = _array(disturbance, "disturbance")
        if b.shape != (nx,):
            raise Error(
                "disturbance has shape %s; a constant bound is a vector of nx = %d entries"
                % (list(b.shape), nx)
            )
        _check_finite(b, "disturbance")
        if (b < 0).any():
            i = int(np.argmax(b < 0))
            raise Error("disturbance has the negative entry %r at [%d] (w must be >= 0)" % (float(b[i]), i))
        w_spec = {"kind": "constant", "file": W_FILE}
        w_tensors, w_meta = {"b": b}, None

    w = _metric(metric_w, nx)

    lam = _number(lambda_, "lambda_")
    if not (lam > 0) or not math.isfinite(lam):
        raise Error("lambda_ must be a positive finite number, got %r" % lam)

    if domain is not None:
        if not isinstance(domain, dict) or set(domain) != {"x", "u"}:
            raise Error('domain must be {"x": region, "u": region}, got %s' % _fmt(domain))
        domain = {"x": _region(domain["x"], "domain.x", nx), "u": _region(domain["u"], "domain.u", nu)}

    if provenance is None:
        provenance = _default_provenance()
    elif not isinstance(provenance, dict):
        raise Error("provenance must be a JSON object (a dict), got %s" % type(provenance).__name__)
    provenance = _json_value(provenance, "provenance")

    f_tensors, f_meta = _mlp_tensors(f_layers)
    components = [
        (F_FILE, f_tensors, f_meta),
        (G_FILE, {"g": _matrix_tensor(gm)}, None),
        (W_FILE, w_tensors, w_meta),
        (METRIC_FILE, {"W": _matrix_tensor(w)}, None),
    ]

    out_dir = os.fspath(out_dir)
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise Error("out_dir %s exists and is not a folder" % out_dir)
    if os.path.isdir(out_dir):
        for entry in sorted(os.listdir(out_dir)):
            if entry not in BUNDLE_FILES:
                raise Error(
                    "out_dir %s holds '%s', which is not part of the bundle (a bundle folder "
                    "holds only model.json and its component files)" % (out_dir, entry)
                )
    try:
        os.makedirs(out_dir, exist_ok=True)
        manifest_path = os.path.join(out_dir, "model.json")
        if os.path.exists(manifest_path):
            os.unlink(manifest_path)  # no stale manifest beside new component files
        files = {}
        for name, tensors, metadata in components:
            files[name] = save_file(tensors, os.path.join(out_dir, name), metadata)
    except OSError as e:
        raise Error("cannot write the bundle to %s (%s)" % (out_dir, e)) from None

    manifest = {
        "format": MODEL_FORMAT,
        "system": sysd,
        "nx": nx,
        "nu": nu,
        "dynamics": {"kind": "network_f_constant_g", "f": F_FILE, "g": G_FILE},
        "disturbance": w_spec,
        "metric": {"kind": "constant", "file": METRIC_FILE},
        "controller": {"kind": "min_norm"},
        "lambda": lam,
        "files": files,
        "provenance": provenance,
    }
    if domain is not None:
        manifest["domain"] = domain
    text = json.dumps(manifest, indent=2, sort_keys=True, ensure_ascii=False, allow_nan=False) + "\n"
    try:
        _write_atomic(manifest_path, text.encode("utf-8"))
    except OSError as e:
        raise Error("cannot write %s (%s)" % (manifest_path, e)) from None
    return manifest
