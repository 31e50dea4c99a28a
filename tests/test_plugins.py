"""Plug-in policies and detectors (hexatip_gym.plugins): MODULE:FACTORY, path/file.py:FACTORY, entry points."""
import json
import shutil
from pathlib import Path

import gymnasium as gym
import pytest

import evaluate
from hexatip_gym.baselines.policies import available_policies, is_known, make_policy
from hexatip_gym.detectors import available_detectors, make_detector
from hexatip_gym.plugins import PluginError, is_spec

ROOT = Path(__file__).resolve().parents[1]
SUITE = """
defaults: {tilt_rate_deg_s: 6.0, tilt_ramp_s: 0.3, hold_s: 1.5, tilt_start_s: 1.0}
scenarios:
  - {name: quick-climb, stance: "135", tilt_azimuth_deg: 90.0, tilt_peak_deg: -40.0}
"""
BAD_MODULE = '''
from hexatip_gym.commands import NOOP
def not_a_policy(env):
    return object()
NOT_CALLABLE = 3
def raises_on_import():
    pass
'''


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    p = tmp_path_factory.mktemp("suite") / "quick.yaml"
    p.write_text(SUITE)
    return str(p)


@pytest.fixture
def env():
    e = gym.make("hexatip_gym/HexapodTip-v0", scenario="climb-135")
    e.reset(seed=0)
    yield e
    e.close()


def _records(out):
    return [json.loads(line) for line in open(out / "episodes.jsonl")]


@pytest.mark.parametrize("name, spec", [
    ("ppo:models/ppo_v3_s0.zip", False), ("sb3:run/model.zip", False), ("detect:tilt+paper", False),
    ("guard:paper", False), ("paper", False), ("examples.custom_policy:make", True),
    ("path/to/file.py:make", True), ("pkg.mod:Class.make", True), ("pkg mod:make", False), ("mod:", False),
])
def test_plugin_specs_are_told_from_the_prefixed_names(name, spec):
    assert is_spec(name) is spec


def test_module_spec_policy_runs_in_spawned_workers(suite, tmp_path, monkeypatch):
    """--workers 2 spawns processes that import the plug-in by name; records equal --workers 1's."""
    monkeypatch.chdir(ROOT)
    argv = ["--policy", "examples.custom_policy:make,none", "--suite", suite, "--no-counterfactual"]
    assert evaluate.main(argv + ["--workers", "1", "--out", str(tmp_path / "w1"), "--plots", str(tmp_path / "p")]) == 0
    assert evaluate.main(argv + ["--workers", "2", "--out", str(tmp_path / "w2")]) == 0
    r1, r2 = _records(tmp_path / "w1"), _records(tmp_path / "w2")
    strip = lambda rs: [{k: v for k, v in r.items() if k not in evaluate.TIMING_FIELDS} for r in rs]  # noqa: E731
    assert strip(r1) == strip(r2)
    plug = next(r for r in r1 if r["policy"] == "examples.custom_policy:make")
    none = next(r for r in r1 if r["policy"] == "none")
    assert plug["triggered"] and not none["triggered"] and not plug.get("error")
    # the ':' of a plug-in name gives a plain figure file name
    assert sorted(p.name for p in (tmp_path / "p").glob("*.png")) == [
        "examples.custom_policy_make_quick-climb.png", "none_quick-climb.png"]


def test_file_spec_policy_is_loaded_by_path_from_another_directory(suite, tmp_path, monkeypatch):
    shutil.copy(ROOT / "examples" / "custom_policy.py", tmp_path / "my_policy.py")
    monkeypatch.chdir(tmp_path)
    spec = "my_policy.py:make"
    assert evaluate.main(["--policy", spec, "--suite", suite, "--workers", "2", "--no-counterfactual",
                          "--out", "out", "--plots", "plots"]) == 0
    (rec,) = _records(tmp_path / "out")
    assert rec["policy"] == spec and rec["triggered"] and not rec.get("error")
    assert [p.name for p in (tmp_path / "plots").glob("*.png")] == ["my_policy.py_make_quick-climb.png"]


@pytest.mark.parametrize("policy, says", [
    ("no_such_module_xyz:make", "cannot import no_such_module_xyz"),
    ("examples.custom_policy:nope", "has no attribute 'nope'"),
    ("missing_file.py:make", "no such file"),
    ("badplug.py:NOT_CALLABLE", "not callable"),
    ("detect:no_such_module_xyz:make+paper", "no_such_module_xyz"),
    ("guard:no_such_module_xyz:make", "no_such_module_xyz"),
])
def test_a_bad_spec_is_one_argparse_line_naming_it(suite, policy, says, tmp_path, monkeypatch, capsys):
    (tmp_path / "badplug.py").write_text(BAD_MODULE)
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as e:
        evaluate.main(["--policy", policy, "--suite", suite])
    assert e.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert ": error: " in last and says in last and policy.split("+")[0].removeprefix("detect:").removeprefix("guard:") in last


def test_a_factory_returning_no_policy_is_refused(env, tmp_path, monkeypatch):
    (tmp_path / "badplug.py").write_text(BAD_MODULE)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(PluginError, match=r"lacks reset\(\), act\(\)"):
        make_policy("badplug.py:not_a_policy", env)


def test_detector_plugin_in_the_detection_track_and_in_detect(tmp_path, monkeypatch, capsys, suite, env):
    monkeypatch.chdir(ROOT)
    spec = "examples.custom_detector:make"
    det = make_detector(spec, env.unwrapped.obs_names)
    det.reset()
    assert det.threshold == 8.0 and det.update(env.reset(seed=0)[0]) == 0.0
    assert evaluate.main(["--detectors", f"{spec},tilt", "--suite", "detect-small", "--episodes", "2",
                          "--workers", "2", "--out", str(tmp_path / "d")]) == 0
    rows = (tmp_path / "d" / "detection.csv").read_text().splitlines()
    # a plug-in has its default threshold only; a built-in also its tuned one (configs/detectors/tuned.yaml)
    assert [tuple(r.split(",")[:2]) for r in rows[1:]] == [(spec, "default"), ("tilt", "default"), ("tilt", "tuned")]
    assert evaluate.main(["--policy", f"detect:{spec}+paper", "--suite", suite, "--workers", "1",
                          "--out", str(tmp_path / "p")]) == 0
    (rec,) = _records(tmp_path / "p")
    assert rec["triggered"] and not rec.get("error")
    with pytest.raises(SystemExit) as e:
        evaluate.main(["--detectors", "examples.custom_detector:nope", "--suite", "detect-small"])
    assert e.value.code == 2 and "has no attribute 'nope'" in capsys.readouterr().err


def _install_entry_points(root: Path, text: str) -> None:
    """A distribution that importlib.metadata finds on sys.path: a dist-info folder with entry_points.txt."""
    info = root / "hexatip_extra-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: hexatip-extra\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(text)
    shutil.copytree(ROOT / "examples", root / "hexatip_extra")


def test_installed_entry_points_add_names(tmp_path, monkeypatch, env):
    _install_entry_points(tmp_path, "[hexatip_gym.policies]\nlow-margin = hexatip_extra.custom_policy:make\n"
                                    "[hexatip_gym.detectors]\nmargin-rate = hexatip_extra.custom_detector:make\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "low-margin" in available_policies() and is_known("low-margin") and is_known("guard:low-margin")
    assert type(make_policy("low-margin", env)).__name__ == "LowMarginPolicy"
    assert "margin-rate" in available_detectors() and is_known("detect:margin-rate+paper")
    assert type(make_detector("margin-rate", env.unwrapped.obs_names)).__name__ == "MarginRateDetector"
    assert not is_known("not-installed")


def test_an_entry_point_may_not_take_a_built_in_name(tmp_path, monkeypatch, env, capsys):
    _install_entry_points(tmp_path, "[hexatip_gym.policies]\npaper = hexatip_extra.custom_policy:make\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert type(make_policy("paper", env)).__name__ == "PaperPolicy"      # the built-in wins
    with pytest.raises(PluginError, match="'paper' .* clashes with a built-in name"):
        available_policies()
    with pytest.raises(SystemExit) as e:
        evaluate.main(["--policy", "paper"])
    assert "clashes with a built-in name" in str(e.value)


def test_plugins_resolve_in_ray_workers(suite, tmp_path, monkeypatch):
    """--backend ray: each Ray task resolves the module spec and the file spec itself."""
    pytest.importorskip("ray")
    monkeypatch.chdir(ROOT)
    specs = "examples.custom_policy:make,examples/custom_policy.py:make"
    assert evaluate.main(["--policy", specs, "--suite", suite, "--backend", "ray", "--workers", "2",
                          "--no-counterfactual", "--out", str(tmp_path)]) == 0
    recs = _records(tmp_path)
    assert [r["policy"] for r in recs] == specs.split(",") and all(r["triggered"] and not r["error"] for r in recs)


def test_the_installed_command_finds_a_module_of_the_working_directory(tmp_path):
    """A console script has no working directory on sys.path (python -m has): the documented
    ``hexatip-evaluate --policy examples.custom_policy:make --suite paper6`` still resolves the example."""
    import subprocess
    exe = shutil.which("hexatip-evaluate")
    if exe is None:
        pytest.skip("hexatip-evaluate is not installed")
    r = subprocess.run([exe, "--policy", "examples.custom_policy:make", "--suite", "paper6", "--episodes", "1",
                        "--workers", "1", "--no-counterfactual", "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    (rec,) = _records(tmp_path)
    assert rec["policy"] == "examples.custom_policy:make" and rec["triggered"]
