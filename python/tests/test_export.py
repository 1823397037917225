"""Tests of safed.safetensors and safed.export_bundle.

Run: PYTHONPATH=python python3 -m unittest discover -s python/tests (from the repository).
The bundle checks run the safed CLI from $SAFED_BIN (default build/src/cli/safed); they are
skipped when it or torch is missing, unless SAFED_REQUIRE_ALL=1 (as under ctest), which makes
a missing one an error.
"""

import collections
import copy
import glob
import hashlib
import json
import math
import os
import struct
import subprocess
import tempfile
import unittest

import numpy as np

import safed
from safed import safetensors as st

try:
    import torch
    from torch import nn
except ImportError:  # the numpy-only tests still run
    torch = None

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SAFED_BIN = os.environ.get("SAFED_BIN", os.path.join(REPO, "build", "src", "cli", "safed"))
HAVE_CLI = os.path.isfile(SAFED_BIN) and os.access(SAFED_BIN, os.X_OK)
if os.environ.get("SAFED_REQUIRE_ALL") == "1" and (torch is None or not HAVE_CLI):
    raise RuntimeError("SAFED_REQUIRE_ALL=1 but torch %s and the CLI at %s %s" % (
        "is missing" if torch is None else "is present", SAFED_BIN,
        "is present" if HAVE_CLI else "is missing"))
needs_torch = unittest.skipUnless(torch is not None, "torch is not importable")
needs_cli = unittest.skipUnless(HAVE_CLI, "no safed CLI at %s (set SAFED_BIN)" % SAFED_BIN)

NX, NU = 4, 2


def planar_double_integrator():
    """The safed-system/1 description: states px, py, vx, vy; inputs ax, ay."""
    return {
        "format": "safed-system/1",
        "name": "planar_double_integrator",
        "states": [
            {"name": "px", "unit": "m"},
            {"name": "py", "unit": "m"},
            {"name": "vx", "unit": "m/s"},
            {"name": "vy", "unit": "m/s"},
        ],
        "inputs": [{"name": "ax", "unit": "m/s^2"}, {"name": "ay", "unit": "m/s^2"}],
        "data_domain": {"lower": [-5, -5, -2, -2], "upper": [5, 5, 2, 2]},
        "input_set": {"lower": [-1.0, -1.0], "upper": [1.0, 1.0]},
        "position_indices": [0, 1],
    }


def true_drift(x):
    """px' = vx, py' = vy, v' = -0.2 v (linear drag); g = [0; I]."""
    return torch.cat([x[:, 2:4], -0.2 * x[:, 2:4]], dim=1)


def trained_f(steps=40, seed=0):
    """A tiny Sequential f fitted to the drift for a few Adam steps (float32, as trained)."""
    torch.manual_seed(seed)
    f = nn.Sequential(
        nn.Linear(NX, 16), nn.Tanh(), nn.Linear(16, 16), nn.Softplus(), nn.Identity(),
        nn.Linear(16, NX),
    )
    low = torch.tensor([-5.0, -5.0, -2.0, -2.0])
    x = low + (-2 * low) * torch.rand(256, NX)
    y = true_drift(x)
    opt = torch.optim.Adam(f.parameters(), lr=1e-2)
    for _ in range(steps):
        opt.zero_grad()
        loss = ((f(x) - y) ** 2).mean()
        loss.backward()
        opt.step()
    return f


def g_matrix():
    return np.vstack([np.zeros((2, 2)), np.eye(2)])


def metric_w():
    a = np.array([[2.0, 0.1, 0.3, 0.0], [0.1, 2.0, 0.0, 0.3], [0.3, 0.0, 1.0, 0.05], [0.0, 0.3, 0.05, 1.0]])
    return 0.5 * (a + a.T)


def run_inspect(folder):
    return subprocess.run(
        [SAFED_BIN, "model", "inspect", folder], capture_output=True, text=True, timeout=300
    )


def sha256_of(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


class TempDirCase(unittest.TestCase):
    def setUp(self):
        self._tmp = tempfile.TemporaryDirectory(prefix="safed-export-test-")
        self.tmp = self._tmp.name

    def tearDown(self):
        self._tmp.cleanup()

    def path(self, *parts):
        return os.path.join(self.tmp, *parts)


# ---------------------------------------------------------------------------- safetensors
class SafetensorsTest(TempDirCase):
    def test_round_trip_is_bit_exact(self):
        tensors = {
            "scalar": np.float64(3.25),
            "empty": np.zeros((0,)),
            "vector": np.array([-0.0, np.nan, np.inf, -np.inf, 5e-324, 1.0 / 3.0]),
            "cube": np.arange(24, dtype=np.float64).reshape(2, 3, 4) / 7.0,
            "ints": [[1, 2], [3, 4]],
        }
        metadata = {"note": 'quotes " and \\ and unicode \u03c0', "k": ""}
        path = self.path("t.safetensors")
        digest = st.save_file(tensors, path, metadata)
        with open(path, "rb") as f:
            data = f.read()
        self.assertEqual(digest, hashlib.sha256(data).hexdigest())
        (n,) = struct.unpack("<Q", data[:8])
        self.assertEqual(n % 8, 0)
        back, meta = st.load_file(path)
        self.assertEqual(meta, metadata)
        self.assertEqual(set(back), set(tensors))
        for name, value in tensors.items():
            want = np.asarray(value, dtype=np.float64)
            self.assertEqual(back[name].dtype, np.float64)
            self.assertEqual(back[name].shape, want.shape, name)
            self.assertEqual(back[name].view(np.uint64).tolist(), want.view(np.uint64).tolist(), name)
        self.assertEqual(st.serialize(back, meta), data)  # and back to the same bytes

    def test_no_metadata_member_when_empty(self):
        data = st.serialize({"a": [1.0]})
        (n,) = struct.unpack("<Q", data[:8])
        self.assertEqual(
            json.loads(data[8:8 + n]), {"a": {"data_offsets": [0, 8], "dtype": "F64", "shape": [1]}}
        )

    @needs_torch
    def test_torch_tensors_are_stored_as_float64(self):
        t = torch.tensor([[0.1, 0.2]], dtype=torch.float32, requires_grad=True)
        back, _ = st.deserialize(st.serialize({"t": t}))
        self.assertEqual(back["t"].tolist(), t.detach().double().tolist())

    def test_shipped_files_reserialize_byte_for_byte(self):
        paths = sorted(glob.glob(os.path.join(REPO, "models", "*", "*.safetensors")))
        if not paths:
            self.skipTest("no shipped bundles under %s/models" % REPO)
        for path in paths:
            with open(path, "rb") as f:
                data = f.read()
            tensors, metadata = st.deserialize(data, path)
            self.assertEqual(st.serialize(tensors, metadata), data, path)

    def test_f32_is_widened_exactly(self):
        values = np.array([0.1, -2.5, 3e38], dtype="<f4")
        header = json.dumps({"x": {"dtype": "F32", "shape": [3], "data_offsets": [0, 12]}}).encode()
        header += b" " * ((8 - len(header) % 8) % 8)
        back, _ = st.deserialize(struct.pack("<Q", len(header)) + header + values.tobytes())
        self.assertEqual(back["x"].tolist(), values.astype(np.float64).tolist())

    def _file(self, header, data=b"", pad=True):
        text = header if isinstance(header, bytes) else json.dumps(header).encode()
        if pad:
            text += b" " * ((8 - len(text) % 8) % 8)
        return struct.pack("<Q", len(text)) + text + data

    def test_malformed_files_are_refused(self):
        good = {"dtype": "F64", "shape": [1], "data_offsets": [0, 8]}
        cases = [
            (b"\x01\x00", "truncated"),
            (struct.pack("<Q", 99) + b"{}", "exceeds the file"),
            (self._file(b"{not json"), "not valid JSON"),
            (self._file(b"[1, 2]"), "not a JSON object"),
            (self._file({"x": dict(good, dtype="I64")}, bytes(8)), "unsupported dtype 'I64'"),
            (self._file({"x": dict(good, dtype="BF16")}, bytes(8)), "unsupported dtype 'BF16'"),
            (self._file({"x": dict(good, extra=1)}, bytes(8)), "exactly dtype, shape and data_offsets"),
            (self._file({"x": dict(good, shape=[1.0])}, bytes(8)), "is not a size"),
            (self._file({"x": dict(good, shape=[-1])}, bytes(8)), "is not a size"),
            (self._file({"x": dict(good, data_offsets=[0, 16])}, bytes(8)), "out of range"),
            (self._file({"x": dict(good, shape=[2])}, bytes(8)), "needs 16 bytes"),
            (self._file({"x": dict(good, data_offsets=[8, 16])}, bytes(16)), "gap in the data buffer"),
            (
                self._file({"x": good, "y": dict(good, data_offsets=[0, 8])}, bytes(8)),
                "overlaps",
            ),
            (self._file({"x": good}, bytes(12)), "4 trailing bytes"),
            (self._file({"__metadata__": {"a": 1}}), "value of 'a' is not a string"),
            (self._file({"__metadata__": []}), "__metadata__ is not an object"),
            (self._file(b'{"x": {}, "x": {}}'), "twice"),
            (self._file(b'{"x": NaN}'), "NaN"),
        ]
        for data, message in cases:
            with self.subTest(message=message):
                with self.assertRaisesRegex(safed.Error, message):
                    st.deserialize(data, "case.safetensors")

    def test_writer_refusals(self):
        with self.assertRaisesRegex(safed.Error, "reserved"):
            st.serialize({"__metadata__": [1.0]})
        with self.assertRaisesRegex(safed.Error, "must map a string to a string"):
            st.serialize({"a": [1.0]}, {"k": 1})
        with self.assertRaisesRegex(safed.Error, "tensor 'a' has dtype"):
            st.serialize({"a": ["x"]})
        with self.assertRaisesRegex(safed.Error, "tensor 'a' has dtype"):
            st.serialize({"a": [1 + 2j]})
        with self.assertRaisesRegex(safed.Error, "cannot read"):
            st.load_file(self.path("missing.safetensors"))


# ---------------------------------------------------------------------------- export
@needs_torch
class ExportTest(TempDirCase):
    @classmethod
    def setUpClass(cls):
        torch.set_num_threads(1)
        cls.f = trained_f()

    def export(self, name="bundle", **overrides):
        args = dict(
            system=planar_double_integrator(),
            f=self.f,
            g=g_matrix(),
            disturbance=np.array([0.05, 0.05, 0.2, 0.2]),
            metric_w=metric_w(),
            lambda_=0.4,
        )
        args.update(overrides)
        out = self.path(name)
        return out, safed.export_bundle(out, **args)

    # -- the bundle loads in the C++ CLI
    @needs_cli
    def test_exported_bundle_inspects(self):
        out, manifest = self.export(
            domain={
                "x": {"kind": "box", "lower": [-5, -5, -2, -2], "upper": [5, 5, 2, 2]},
                "u": {"kind": "box", "lower": [-1, -1], "upper": [1, 1]},
            },
            provenance={"seed": 0, "note": "unit test", "losses": np.array([1.0, 0.5])},
        )
        r = run_inspect(out)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("model bundle of planar_double_integrator (nx = 4, nu = 2)", r.stdout)
        self.assertIn("network_f_constant_g (constant g)", r.stdout)
        self.assertRegex(r.stdout, r"disturbance\s+constant")
        self.assertRegex(r.stdout, r"metric\s+constant")
        self.assertIn("orthogonality condition by construction: yes", r.stdout)
        self.assertEqual(r.stdout.count("(verified)"), 4)
        self.assertEqual(manifest["provenance"]["losses"], [1.0, 0.5])

    @needs_cli
    def test_network_disturbance_inspects(self):
        torch.manual_seed(1)
        on_velocities = nn.Sequential(nn.Linear(2, 8), nn.ReLU(), nn.Linear(8, NX), nn.Softplus())
        out, manifest = self.export("w_selected", disturbance=on_velocities, disturbance_inputs=[2, 3])
        self.assertEqual(manifest["disturbance"], {"kind": "network", "file": "w.safetensors", "inputs": [2, 3]})
        r = run_inspect(out)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertRegex(r.stdout, r"disturbance\s+network")

        on_all = nn.Sequential(nn.Linear(NX + NU, 8), nn.Tanh(), nn.Linear(8, NX), nn.ReLU())
        out, manifest = self.export("w_all", disturbance=on_all, disturbance_inputs=list(range(NX + NU)))
        self.assertNotIn("inputs", manifest["disturbance"])  # all of [x; u], as the C++ writer
        r = run_inspect(out)
        self.assertEqual(r.returncode, 0, r.stderr)

    @needs_cli
    def test_system_from_a_file_and_state_dict_form(self):
        system_path = self.path("system.json")
        with open(system_path, "w") as f:
            json.dump(planar_double_integrator(), f)
        pair = (self.f.state_dict(), ["tanh", "softplus", "identity"])
        out, manifest = self.export(system=system_path, f=pair)
        r = run_inspect(out)
        self.assertEqual(r.returncode, 0, r.stderr)
        seq_out, _ = self.export("from_sequential")
        with open(os.path.join(out, "f.safetensors"), "rb") as a, open(
            os.path.join(seq_out, "f.safetensors"), "rb"
        ) as b:
            self.assertEqual(a.read(), b.read())

    @needs_cli
    def test_tampered_component_is_refused(self):
        out, _ = self.export()
        path = os.path.join(out, "f.safetensors")
        with open(path, "r+b") as f:
            f.seek(-1, os.SEEK_END)
            last = f.read(1)
            f.seek(-1, os.SEEK_END)
            f.write(bytes([last[0] ^ 0x01]))
        r = run_inspect(out)
        self.assertEqual(r.returncode, 2, r.stdout + r.stderr)
        self.assertIn("sha256 mismatch", r.stderr)
        self.assertIn("f.safetensors", r.stderr)

    # -- what the bundle holds
    def test_manifest_members_and_digests(self):
        out, manifest = self.export()
        with open(os.path.join(out, "model.json")) as f:
            on_disk = json.load(f)
        self.assertEqual(on_disk, manifest)
        self.assertEqual(
            set(on_disk),
            {"format", "system", "nx", "nu", "dynamics", "disturbance", "metric", "controller",
             "lambda", "files", "provenance"},
        )
        self.assertEqual(on_disk["format"], "safed-model/3")
        self.assertEqual((on_disk["nx"], on_disk["nu"]), (NX, NU))
        self.assertEqual(on_disk["dynamics"], {"kind": "network_f_constant_g", "f": "f.safetensors", "g": "g.safetensors"})
        self.assertEqual(on_disk["disturbance"], {"kind": "constant", "file": "w.safetensors"})
        self.assertEqual(on_disk["metric"], {"kind": "constant", "file": "metric.safetensors"})
        self.assertEqual(on_disk["controller"], {"kind": "min_norm"})
        self.assertEqual(on_disk["lambda"], 0.4)
        self.assertEqual(on_disk["system"]["data_domain"]["lower"], [-5.0, -5.0, -2.0, -2.0])
        self.assertEqual(sorted(os.listdir(out)), sorted(["model.json"] + list(on_disk["files"])))
        for name, digest in on_disk["files"].items():
            self.assertEqual(sha256_of(os.path.join(out, name)), digest, name)

    def test_bundle_stores_torch_f(self):
        out, _ = self.export()
        tensors, metadata = st.load_file(os.path.join(out, "f.safetensors"))
        state = self.f.state_dict()
        self.assertEqual(set(tensors), set(state))
        for key, value in state.items():  # float32 widened exactly
            self.assertTrue(np.array_equal(tensors[key], value.double().numpy()), key)
        arch = json.loads(metadata["safed_architecture"])
        self.assertEqual(
            arch,
            {"format": "safed-mlp/1", "input_dim": 4, "layers": [
                {"index": 0, "out": 16, "activation": "tanh"},
                {"index": 2, "out": 16, "activation": "softplus"},
                {"index": 5, "out": 4, "activation": "identity"}]},
        )
        layers = safed.read_mlp(os.path.join(out, "f.safetensors"))
        rng = np.random.default_rng(3)
        x = rng.uniform([-5, -5, -2, -2], [5, 5, 2, 2], size=(500, NX))
        x[0] = [0.0, 0.0, 30.0, -30.0]  # far out: softplus past its threshold
        stored = safed.mlp_forward(layers, x)
        f64 = copy.deepcopy(self.f).double()
        with torch.no_grad():
            reference = f64(torch.from_numpy(x)).numpy()
            in_f32 = self.f(torch.from_numpy(x).float()).double().numpy()
        self.assertLess(np.max(np.abs(stored - reference)), 1e-12)
        self.assertLess(np.max(np.abs(stored - in_f32)), 1e-4)

        g, _ = st.load_file(os.path.join(out, "g.safetensors"))
        self.assertTrue(np.array_equal(g["g"], g_matrix()))
        w, _ = st.load_file(os.path.join(out, "metric.safetensors"))
        self.assertTrue(np.array_equal(w["W"], metric_w()))
        b, _ = st.load_file(os.path.join(out, "w.safetensors"))
        self.assertEqual(b["b"].tolist(), [0.05, 0.05, 0.2, 0.2])

    def test_state_dict_writer_matches_the_cpp_writer(self):
        path = os.path.join(REPO, "models", "jackal", "f.safetensors")
        if not os.path.exists(path):
            self.skipTest("no shipped jackal bundle")
        tensors, _ = st.load_file(path)
        layers = safed.read_mlp(path)
        pair = (tensors, [l["activation"] for l in layers])
        f_layers = safed.export._network_layers(pair, "f", 5, 5, "x")
        t, m = safed.export._mlp_tensors(f_layers)
        with open(path, "rb") as f:
            self.assertEqual(st.serialize(t, m), f.read())

    def test_one_input_stores_g_as_a_vector(self):
        system = planar_double_integrator()
        system["inputs"] = system["inputs"][:1]
        system["input_set"] = {"lower": [-1.0], "upper": [1.0]}
        out, _ = self.export(system=system, g=[[0.0], [0.0], [1.0], [0.0]])
        g, _ = st.load_file(os.path.join(out, "g.safetensors"))
        self.assertEqual(g["g"].shape, (4,))  # the C++ reads an n x 1 matrix as shape [n]
        if HAVE_CLI:
            r = run_inspect(out)
            self.assertEqual(r.returncode, 0, r.stderr)

    def test_reexport_replaces_the_bundle(self):
        out, first = self.export()
        out, second = self.export(lambda_=0.7)
        self.assertEqual(second["lambda"], 0.7)
        self.assertEqual(first["files"], second["files"])

    # -- refusals
    def assertRefused(self, pattern, name=None, **overrides):
        self._refusals = getattr(self, "_refusals", 0) + 1
        name = name or "refused%d" % self._refusals
        with self.assertRaisesRegex(safed.Error, pattern):
            self.export(name, **overrides)
        out = self.path(name)
        self.assertFalse(os.path.exists(out) and os.listdir(out), "files written before refusing")

    def test_bad_g(self):
        self.assertRefused(r"g has shape \[4, 3\], must be nx x nu = 4 x 2", g=np.zeros((4, 3)))
        self.assertRefused(r"g has shape \[8\]", g=np.zeros(8))
        bad = g_matrix()
        bad[3, 1] = np.nan
        self.assertRefused(r"g has a non-finite value nan at \[3, 1\]", g=bad)
        self.assertRefused(r"tensor 'g' has dtype", g="identity")

    def test_bad_f_shapes(self):
        self.assertRefused(r"f: the first Linear \(index 0\) takes 3 inputs", f=nn.Sequential(nn.Linear(3, 4)))
        self.assertRefused(
            r"f: the last Linear \(index 2\) outputs 5 values",
            f=nn.Sequential(nn.Linear(4, 8), nn.ReLU(), nn.Linear(8, 5)),
        )
        self.assertRefused(
            r"f: tensor '2.weight' has 7 columns, the previous Linear \(index 0\) outputs 8",
            f=nn.Sequential(nn.Linear(4, 8), nn.ReLU(), nn.Linear(7, 4)),
        )
        self.assertRefused(r"holds no Linear", f=nn.Sequential(nn.Identity()))

    def test_unsupported_modules(self):
        self.assertRefused(
            r"f: module 1 \(LeakyReLU.*\) is not supported",
            f=nn.Sequential(nn.Linear(4, 8), nn.LeakyReLU(), nn.Linear(8, 4)),
        )
        self.assertRefused(
            r"module 1 \(Sigmoid\(\)\) is not supported",
            f=nn.Sequential(nn.Linear(4, 8), nn.Sigmoid(), nn.Linear(8, 4)),
        )
        self.assertRefused(
            r"only Softplus\(beta=1, threshold=20\) is supported, got beta=2",
            f=nn.Sequential(nn.Linear(4, 8), nn.Softplus(beta=2), nn.Linear(8, 4)),
        )
        self.assertRefused(
            r"threshold=10",
            f=nn.Sequential(nn.Linear(4, 8), nn.Softplus(threshold=10), nn.Linear(8, 4)),
        )
        self.assertRefused(
            r"module 2 \(Tanh\(\)\) is a second activation after the Linear at index 0",
            f=nn.Sequential(nn.Linear(4, 8), nn.ReLU(), nn.Tanh(), nn.Linear(8, 4)),
        )
        self.assertRefused(
            r"module 0 \(ReLU\(\)\) comes before the first Linear",
            f=nn.Sequential(nn.ReLU(), nn.Linear(4, 4)),
        )
        self.assertRefused(r"has no bias", f=nn.Sequential(nn.Linear(4, 4, bias=False)))
        self.assertRefused(
            r"module name 'fc' at position 0",
            f=nn.Sequential(collections.OrderedDict([("fc", nn.Linear(4, 4))])),
        )
        self.assertRefused(
            r"module 0 \(Sequential", f=nn.Sequential(nn.Sequential(nn.Linear(4, 4)))
        )
        self.assertRefused(r"type Linear is not an nn.Sequential", f=nn.Linear(4, 4))
        self.assertRefused(r"f must be a torch.nn.Sequential or a pair", f=42)

    def test_weight_norm_keys_do_not_match(self):
        f = nn.Sequential(nn.Linear(4, 4))
        f[0] = nn.utils.weight_norm(f[0])
        self.assertRefused(r"f: state_dict key '0.weight_[gv]' does not match", f=f)
        hooked = nn.Sequential(nn.Linear(4, 4))
        hooked[0].register_forward_hook(lambda module, args, out: 2 * out)
        self.assertRefused(r"f: module 0 \(Linear.*\) has forward hooks", f=hooked)

    def test_non_finite_weights(self):
        f = copy.deepcopy(self.f)
        with torch.no_grad():
            f[2].weight[1, 2] = float("nan")
        self.assertRefused(r"f: tensor '2.weight' has a non-finite value nan at \[1, 2\]", f=f)
        f = copy.deepcopy(self.f)
        with torch.no_grad():
            f[5].bias[3] = float("inf")
        self.assertRefused(r"f: tensor '5.bias' has a non-finite value inf at \[3\]", f=f)

    def test_bad_state_dicts(self):
        sd = {k: v.clone() for k, v in self.f.state_dict().items()}
        acts = ["tanh", "softplus", "identity"]
        renamed = dict(sd)
        renamed["fc.weight"] = renamed.pop("0.weight")
        self.assertRefused(r"state_dict key 'fc.weight' does not match", f=(renamed, acts))
        prefixed = {"model." + k: v for k, v in sd.items()}
        self.assertRefused(r"state_dict key 'model.0.weight'", f=(prefixed, acts))
        no_bias = dict(sd)
        del no_bias["2.bias"]
        self.assertRefused(r"has '2.weight' but no '2.bias'", f=(no_bias, acts))
        self.assertRefused(r"activation 'gelu' of layer 2 is not supported", f=(sd, ["tanh", "gelu", "identity"]))
        self.assertRefused(r"2 activations .* for 3 Linear layers", f=(sd, ["tanh", "softplus"]))
        self.assertRefused(r"a state_dict alone", f=sd)
        consecutive = {"0.weight": np.eye(4), "0.bias": np.zeros(4), "1.weight": np.eye(4), "1.bias": np.zeros(4)}
        self.assertRefused(r"activation 'relu' of layer 0, but the next Linear is at index 1",
                           f=(consecutive, ["relu", "identity"]))
        wrong_shape = dict(sd)
        wrong_shape["0.bias"] = torch.zeros(15)
        self.assertRefused(r"tensor '0.bias' has shape \[15\], the weight has 16 rows", f=(wrong_shape, acts))

    def test_bad_metric(self):
        self.assertRefused(r"metric_w is not positive definite \(smallest eigenvalue -1",
                           metric_w=np.diag([1.0, 1.0, 1.0, -1.0]))
        self.assertRefused(r"metric_w is not positive definite", metric_w=np.diag([1.0, 1.0, 1.0, 0.0]))
        asym = metric_w()
        asym[0, 1] += 1e-3
        self.assertRefused(r"metric_w is not symmetric", metric_w=asym)
        self.assertRefused(r"metric_w has shape \[3, 3\]", metric_w=np.eye(3))
        bad = np.eye(4)
        bad[2, 2] = np.inf
        self.assertRefused(r"metric_w has a non-finite value inf at \[2, 2\]", metric_w=bad)

    def test_bad_disturbance(self):
        self.assertRefused(r"disturbance has the negative entry -0.1 at \[2\]", disturbance=[0.1, 0.1, -0.1, 0.1])
        self.assertRefused(r"disturbance has shape \[6\]", disturbance=np.ones(6))
        self.assertRefused(r"disturbance has a non-finite value nan at \[0\]", disturbance=[np.nan, 0, 0, 0])
        self.assertRefused(
            r"disturbance: the output activation is 'identity'",
            disturbance=nn.Sequential(nn.Linear(6, 8), nn.ReLU(), nn.Linear(8, 4)),
        )
        self.assertRefused(
            r"disturbance: the first Linear \(index 0\) takes 6 inputs, the selected disturbance_inputs has 2",
            disturbance=nn.Sequential(nn.Linear(6, 4), nn.Softplus()), disturbance_inputs=[2, 3],
        )
        self.assertRefused(
            r"takes 4 inputs, \[x; u\] \(nx \+ nu\) has 6",
            disturbance=nn.Sequential(nn.Linear(4, 4), nn.Softplus()),
        )
        net = nn.Sequential(nn.Linear(2, 4), nn.Softplus())
        self.assertRefused(r"strictly increasing .* got 1 at position 1", disturbance=net, disturbance_inputs=[3, 1])
        self.assertRefused(r"got 6 at position 1", disturbance=net, disturbance_inputs=[0, 6])
        self.assertRefused(r"got True at position 0", disturbance=net, disturbance_inputs=[True, 2])
        self.assertRefused(r"non-empty list", disturbance=net, disturbance_inputs=[])
        self.assertRefused(r"are for a network disturbance only", disturbance_inputs=[2, 3])

    def test_bad_lambda(self):
        for value, pattern in [(0.0, "positive finite number, got 0.0"), (-1, "got -1.0"),
                               (float("nan"), "got nan"), (float("inf"), "got inf"),
                               (True, "True is not a number"), ("0.5", "'0.5' is not a number"),
                               (np.array([0.5]), r"is not a number \(shape \[1\]\)")]:
            with self.subTest(value=value):
                self.assertRefused(pattern, lambda_=value)
        out, manifest = self.export("tensor_lambda", lambda_=torch.tensor(0.25))
        self.assertEqual(manifest["lambda"], 0.25)

    def test_bad_systems(self):
        def system(**changes):
            s = planar_double_integrator()
            s.update(changes)
            return s

        states = planar_double_integrator()["states"]
        cases = [
            (system(format="safed-system/2"), r"field 'format': format 'safed-system/2'"),
            (system(name="1robot"), r"field 'name': name '1robot' is not an identifier"),
            (system(states=states[:3] + [{"name": "px", "unit": "m"}]),
             r"field 'states\[3\].name': the dataset column 'px' would appear twice"),
            (system(inputs=[{"name": "xdot_px", "unit": "1"}, {"name": "ay", "unit": "1"}]),
             r"field 'states\[0\].name': the dataset column 'xdot_px'"),
            (system(states=states[:3] + [{"name": "vy", "unit": ""}]), r"field 'states\[3\].unit': 'vy' has an empty unit"),
            (system(states=states[:3] + [{"name": "vy"}]), r"field 'states\[3\].unit': missing member"),
            (system(states=states[:3] + [{"name": "vy", "unit": "m/s", "colour": "red"}]),
             r"field 'states\[3\].colour': unknown member"),
            (system(mass=1.0), r"field 'mass': unknown member"),
            (system(data_domain={"lower": [0, -5, -2, -2], "upper": [0, 5, 2, 2]}),
             r"field 'data_domain': lower 0.0 is not below upper 0.0 for 'px'"),
            (system(data_domain={"lower": [-5, -5, -2], "upper": [5, 5, 2]}),
             r"field 'data_domain.lower': has 3 entries, expected 4"),
            (system(position_indices=[0, 0]), r"position index 0 is not a distinct"),
            (system(position_indices=[]), r"must list 1 to 3 states"),
            (system(states=states[:2] + [{"name": "th", "unit": "rad", "angle": True}] + states[3:],
                    data_domain={"lower": [-5, -5, -4, -2], "upper": [5, 5, 4, 2]}),
             r"the angle 'th' must stay within \[-pi, pi\], got \[-4.0, 4.0\]"),
            (system(states=states[:2] + [{"name": "th", "unit": "rad", "angle": True}] + states[3:],
                    position_indices=[2]),
             r"position index 2 is not a distinct, non-angle state"),
            (self.path("no_such_system.json"), r"cannot read the system description"),
            ([1, 2], r"must be a JSON object"),
        ]
        for value, pattern in cases:
            with self.subTest(pattern=pattern):
                self.assertRefused(pattern, system=value)

    def test_bad_domain_and_provenance(self):
        box4 = {"kind": "box", "lower": [-1] * 4, "upper": [1] * 4}
        self.assertRefused(r"domain.u.lower must be 2 finite numbers", domain={"x": box4, "u": box4})
        self.assertRefused(r"domain must be", domain={"x": box4})
        self.assertRefused(r"domain.x: kind 'sphere'", domain={"x": {"kind": "sphere"}, "u": box4})
        self.assertRefused(r"provenance cannot be written as JSON", provenance={"x": object()})
        self.assertRefused(r"provenance cannot be written as JSON", provenance={"x": float("nan")})
        self.assertRefused(r"provenance must be a JSON object", provenance=["a"])

    def test_foreign_files_in_out_dir(self):
        os.makedirs(self.path("busy"))
        with open(self.path("busy", "notes.txt"), "w") as f:
            f.write("hello")
        with self.assertRaisesRegex(safed.Error, r"holds 'notes.txt', which is not part of the bundle"):
            self.export("busy")
        self.assertEqual(os.listdir(self.path("busy")), ["notes.txt"])

    def test_error_is_a_value_error(self):
        self.assertTrue(issubclass(safed.Error, ValueError))


if __name__ == "__main__":
    unittest.main()
