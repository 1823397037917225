"""A robot that is none of safed's simulators, audited only from files.

A planar double integrator (px, py, vx, vy; inputs ax, ay) is simulated here as a robot's log
at 50 Hz with bounded uniform noise, turned into datasets by `safed data from-log`, its mean
dynamics trained in PyTorch and exported by this package, then certified, planned for
and checked by the CLI. Every seed is fixed, so the run is deterministic. The log is a forward-Euler
simulation, so x_(k+1) - x_k = dt xdot_k: the Savitzky-Golay derivative at k lags by half a
step (up to dt |u| / 2 = 0.02 on the positions), a differentiation error that w and phi cover.
"""

import json
import os
import shutil
import subprocess
import tempfile
import unittest

import numpy as np

import safed

try:
    from safed import core
except ImportError:
    core = None

try:
    import torch
    from torch import nn
except ImportError:
    torch = None

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SAFED_BIN = os.environ.get("SAFED_BIN", os.path.join(REPO, "build", "src", "cli", "safed"))
HAVE_CLI = os.path.isfile(SAFED_BIN) and os.access(SAFED_BIN, os.X_OK)
if os.environ.get("SAFED_REQUIRE_ALL") == "1" and (torch is None or not HAVE_CLI or core is None):
    raise RuntimeError("SAFED_REQUIRE_ALL=1 needs torch, the CLI at %s and the compiled module "
                       "_safed_core on PYTHONPATH" % SAFED_BIN)

SYSTEM = {
    "format": "safed-system/1", "name": "planar_robot",
    "states": [{"name": "px", "unit": "m"}, {"name": "py", "unit": "m"},
               {"name": "vx", "unit": "m/s"}, {"name": "vy", "unit": "m/s"}],
    "inputs": [{"name": "ax", "unit": "m/s^2"}, {"name": "ay", "unit": "m/s^2"}],
    "data_domain": {"lower": [-5, -5, -1, -1], "upper": [5, 5, 1, 1]},
    "input_set": {"lower": [-2, -2], "upper": [2, 2]},
    "position_indices": [0, 1],
}
NOISE = np.array([0.005, 0.005, 0.02, 0.02])  # the robot's disturbance bound, per state
DT = 0.02  # 50 Hz


def simulate_log(path, seed, segments, steps):
    """Writes a log at 50 Hz: a smooth tracking controller follows a Lissajous target."""
    rng = np.random.default_rng(seed)
    lines = ["t,px,py,vx,vy,ax,ay,segment"]
    for s in range(segments):
        x = np.concatenate([rng.uniform(-3, 3, 2), np.zeros(2)])
        freq, phase = rng.uniform(0.05, 0.2, 2), rng.uniform(0, 2 * np.pi, 2)
        for k in range(steps):
            t = k * DT
            target = 3.5 * np.sin(2 * np.pi * freq * t + phase)
            v_des = 0.8 * np.tanh(0.6 * (target - x[:2]))
            u = np.clip(1.5 * (v_des - x[2:]), -2, 2)
            lines.append(",".join([repr(t)] + [repr(float(v)) for v in x] +
                                  [repr(float(v)) for v in u] + [str(s)]))
            xdot = np.concatenate([x[2:], u]) + rng.uniform(-NOISE, NOISE)
            x = x + DT * xdot
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def read_dataset(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    col = {name: i for i, name in enumerate(header)}
    x = data[:, [col[n] for n in ("px", "py", "vx", "vy")]]
    u = data[:, [col[n] for n in ("ax", "ay")]]
    xdot = data[:, [col["xdot_" + n] for n in ("px", "py", "vx", "vy")]]
    return x, u, xdot


def run(*args, expect=0):
    r = subprocess.run([SAFED_BIN] + list(args), capture_output=True, text=True)
    if r.returncode != expect:
        raise AssertionError("safed %s: exit %d, expected %d\n%s%s" % (
            " ".join(args), r.returncode, expect, r.stdout, r.stderr))
    return r


@unittest.skipUnless(torch is not None and HAVE_CLI, "needs torch and the safed CLI")
class AuditYourOwnRobot(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.root = tempfile.mkdtemp(prefix="safed_own_robot_")
        with open(cls.path("system.json"), "w") as f:
            json.dump(SYSTEM, f)
        simulate_log(cls.path("train_log.csv"), 1, 20, 3000)
        simulate_log(cls.path("val_log.csv"), 2, 300, 3000)
        for name in ("train", "val"):
            run("data", "from-log", "--log", cls.path(name + "_log.csv"), "--system-file",
                cls.path("system.json"), "--out", cls.path(name + ".csv"))

    @classmethod
    def path(cls, name):
        return os.path.join(cls.root, name)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.root, ignore_errors=True)

    def export_model(self, out):
        x, u, xdot = read_dataset(self.path("train.csv"))
        g = np.vstack([np.zeros((2, 2)), np.eye(2)])
        target = xdot - u @ g.T
        torch.manual_seed(0)
        torch.set_num_threads(1)
        f = nn.Sequential(nn.Linear(4, 32), nn.Tanh(), nn.Linear(32, 4)).double()
        xt, yt = torch.from_numpy(x), torch.from_numpy(target)
        opt = torch.optim.LBFGS(f.parameters(), lr=1.0, max_iter=500, history_size=20,
                                line_search_fn="strong_wolfe")

        def closure():
            opt.zero_grad()
            loss = ((f(xt) - yt) ** 2).mean()
            loss.backward()
            return loss

        opt.step(closure)
        with torch.no_grad():
            residual = np.abs(f(xt).numpy() - target)
        # A constant bound above every training residual (the robot's noise plus the model's
        # and the derivative's error).
        w = 1.2 * residual.max(axis=0) + 1e-3
        metric_w = np.block([[np.eye(2), -1.5 * np.eye(2)], [-1.5 * np.eye(2), 4 * np.eye(2)]])
        box = lambda b: {"kind": "box", "lower": b["lower"], "upper": b["upper"]}
        domain = {"x": box(SYSTEM["data_domain"]), "u": box(SYSTEM["input_set"])}
        safed.export_bundle(out, self.path("system.json"), f, g, w, metric_w, 0.5, domain=domain,
                            provenance={"trained_by": "test_audit_own_robot (PyTorch)"})
        return w

    def test_log_to_checked_plan(self):
        with open(self.path("train.csv.json")) as f:
            manifest = json.load(f)
        self.assertEqual(manifest["mode"], "log")
        dependence = manifest["dependence"]
        self.assertGreater(dependence["exceedances"], 100)
        self.assertTrue(0.5 <= dependence["extremal_index"] <= 1.0, dependence)
        # A bound above the measured index refuses (exit 3) and writes nothing.
        r = run("data", "from-log", "--log", self.path("train_log.csv"), "--system-file",
                self.path("system.json"), "--out", self.path("strict.csv"),
                "--min-extremal-index", str(min(1.0, dependence["extremal_index"] + 0.01)), expect=3)
        self.assertIn("kept rows are dependent", r.stderr)
        self.assertFalse(os.path.exists(self.path("strict.csv")))
        model = self.path("model")
        w = self.export_model(model)
        self.assertTrue(np.all(w >= NOISE), w)  # w covers the robot's noise bound
        out = run("model", "inspect", model).stdout
        self.assertIn("model bundle of planar_robot", out)
        run("key", "generate", "--out", self.path("k"))
        cert = self.path("cert.json")
        # 81,600 validation rows and 250 phi batches (the jackal's documented setting): with
        # 27,200 rows and the default 50 batches phi's xi interval reached 0 (refused).
        r = run("certify", "--model", model, "--validation", self.path("val.csv"), "--key",
                self.path("k.key"), "--seed", "3", "--delta-u-radius", "5", "--phi-batches", "250", "--out", cert)
        self.assertIn("planar_robot", run("cert", "show", cert).stdout, r.stdout)
        run("cert", "verify", cert, "--model", model, "--trust", self.path("k.pub"))
        # A scenario for the robot: a wall with a gap; U is the description's (none given).
        scenario = {
            "format": "safed-scenario/1", "name": "gap", "system": "planar_robot",
            "position_indices": [0, 1], "bounds": {"lower": [-5, -5], "upper": [5, 5]},
            "robot_radius_m": 0.1,
            "obstacles": [{"kind": "box", "lower": [-0.5, -5], "upper": [0.5, -1.2]},
                          {"kind": "box", "lower": [-0.5, 1.2], "upper": [0.5, 5]}],
            "start": [-3.5, 0, 0, 0], "goal": {"indices": [0, 1], "center": [3.5, 0], "mu": 0.5},
            "eta0": 0.01,
            "planner": {"dt_s": 0.5, "substeps_per_edge": 5, "max_iterations": 5000,
                        "nearest_indices": [0, 1, 2, 3], "nearest_weights": [1, 1, 0.5, 0.5]}}
        with open(self.path("scenario.json"), "w") as f:
            json.dump(scenario, f)
        plan = self.path("plan.json")
        gate = ["--model", model, "--cert", cert, "--trust", self.path("k.pub"), "--scenario",
                self.path("scenario.json")]
        run("plan", *gate, "--seed", "1", "--out", plan)
        checked = run("plan", "check", plan, *gate).stdout
        self.assertIn("tube checked on", checked)
        if core is not None:
            self.same_through_python(model, cert, plan, checked)
        # Executing needs a simulator, which this robot has not: one line says so.
        r = run("execute", "--plan", plan, *gate, "--out", self.path("runs.json"), expect=2)
        self.assertIn("system 'planar_robot' has none", r.stderr)

    def same_through_python(self, model, cert, plan, checked):
        """Certify, verify and check through safed.core: the CLI's numbers, to the bit."""
        pub = self.path("k.pub")
        cli = json.loads(run("cert", "verify", cert, "--model", model, "--trust", pub, "--json").stdout)
        ledger = self.path("attempts.jsonl")
        s = core.certify(model, self.path("val.csv"), self.path("k.key"), self.path("cert_py.json"),
                         seed=3, delta_u_radius=5, phi_batches=250, ledger=ledger)
        self.assertTrue(s["certified"], s["brief_report"])
        self.assertEqual((s["ledger"]["index"], s["ledger"]["attempt"]), (1, 1))
        first = core.verify_certificate(self.path("cert_py.json"), [pub], ledger=ledger,
                                        require_first_attempt=True)
        self.assertTrue(first["valid"], first)
        self.assertEqual(first["ledger"]["chainHead"], s["ledger"]["chain_head"])
        unrecorded = core.verify_certificate(cert, [pub], ledger=ledger)
        self.assertEqual(unrecorded["check"], "ledger_missing")
        self.assertEqual(s["status"], "certified")
        by_name = {name: c["value"] for name, c in s["constants"].items()}
        self.assertEqual(by_name, cli["constants"])  # exact: the same code on the same draws
        v = core.verify_certificate(cert, [pub], model=model)
        self.assertTrue(v["valid"])
        self.assertEqual(v["constants"], cli["constants"])
        c = core.check_plan(plan, model, self.path("scenario.json"), cert=cert, trust=[pub])
        self.assertTrue(c["passed"], c)
        self.assertIn(c["brief"], checked)
        # Planning through Python writes the CLI's plan, byte for byte (same seed, same code).
        py_plan = self.path("plan_py.json")
        p = core.plan(model, self.path("scenario.json"), py_plan, cert=cert, trust=[pub], seed=1)
        self.assertEqual(p["status"], "solved", p)
        with open(plan, "rb") as a, open(py_plan, "rb") as b:
            self.assertEqual(a.read(), b.read())
        self.assertTrue(core.check_plan(py_plan, model, self.path("scenario.json"), cert=cert,
                                        trust=[pub])["passed"])
        tampered = self.path("tampered_cert.json")
        with open(cert) as f:
            text = f.read()
        with open(tampered, "w") as f:
            f.write(text.replace('"payload":"eyJ', '"payload":"eyK', 1))
        bad = core.verify_certificate(tampered, [pub], model=model)
        self.assertFalse(bad["valid"])
        r = run("cert", "verify", tampered, "--model", model, "--trust", pub, "--json", expect=3)
        self.assertEqual(json.loads(r.stdout)["check"], bad["check"])

    def test_bad_files_are_one_located_error_each(self):
        with open(self.path("val.csv")) as f:
            lines = f.read().split("\n")
        lines[0] = lines[0].replace("xdot_vy,", "")
        bad = self.path("missing_column.csv")
        with open(bad, "w") as f:
            f.write("\n".join(line if i == 0 else ",".join(line.split(",")[:-3] + line.split(",")[-2:])
                              for i, line in enumerate(lines) if line) + "\n")
        model = self.path("model_bad")
        self.export_model(model)
        run("key", "generate", "--out", self.path("kb"))
        r = run("certify", "--model", model, "--validation", bad, "--key", self.path("kb.key"),
                "--out", self.path("c.json"), expect=2)
        self.assertIn("missing column 'xdot_vy'", r.stderr)
        if core is not None:  # the same message through Python, as safed.Error
            with self.assertRaises(safed.Error) as e:
                core.certify(model, bad, self.path("kb.key"), self.path("c.json"))
            self.assertIn("safed: error: " + str(e.exception), r.stderr)
        described = dict(SYSTEM, wheels=4)
        with open(self.path("bad_system.json"), "w") as f:
            json.dump(described, f)
        r = run("data", "from-log", "--log", self.path("train_log.csv"), "--system-file",
                self.path("bad_system.json"), "--out", self.path("x.csv"), expect=2)
        self.assertIn("field 'wheels'", r.stderr)
        with open(os.path.join(model, "w.safetensors"), "r+b") as f:
            f.seek(-1, 2)
            last = f.read(1)
            f.seek(-1, 2)
            f.write(bytes([last[0] ^ 1]))
        r = run("model", "inspect", model, expect=2)
        self.assertIn("sha256 mismatch", r.stderr)
        if core is not None:
            with self.assertRaises(safed.Error) as e:
                core.Bundle(model)
            self.assertIn("safed: error: " + str(e.exception), r.stderr)


if __name__ == "__main__":
    unittest.main()
