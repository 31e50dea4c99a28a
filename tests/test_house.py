"""The package's structure: one-way imports, the paper's method free of MuJoCo/Gymnasium, size limits,
the shipped YAML as the one source of the constants, package data found through importlib.resources."""
from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

import hexatip_gym
from hexatip_gym import params

ROOT = Path(__file__).resolve().parents[1]
# the source folders and the module names they install as (pyproject: package-dir)
SOURCES = {"hexatip_gym": ROOT / "hexatip_gym", "hexatip_gym.baselines": ROOT / "baselines"}


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg, folder in SOURCES.items():
        for p in folder.rglob("*.py"):
            rel = p.relative_to(folder).with_suffix("").parts
            if pkg == "hexatip_gym" and rel[0] == "baselines":
                continue
            name = ".".join((pkg,) + tuple(x for x in rel if x != "__init__"))
            mods[name] = p
    return mods


def _imports(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """Every package module that ``name`` imports, at module level or inside functions."""
    tree = ast.parse(path.read_text())
    is_pkg = path.name == "__init__.py"
    out = set()
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_pkg else 0)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # "from pkg import submodule" imports the submodule; "from pkg import name" the package
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in mods else mod for a in node.names]
        for t in targets:
            while t and t not in mods:
                t = t.rpartition(".")[0]
            if t and t != name and t != "hexatip_gym":
                out.add(t)
    return out


def _graph():
    mods = _modules()
    return mods, {m: _imports(m, p, mods) for m, p in mods.items()}


def test_no_import_cycle():
    mods, g = _graph()
    state: dict[str, int] = {}

    def visit(m, stack):
        state[m] = 1
        for n in g[m]:
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(n):] + [n]))
            if n not in state:
                visit(n, stack + [n])
        state[m] = 2

    for m in mods:
        if m not in state:
            visit(m, [m])


def test_method_is_pure_numpy():
    """The paper's maths (hexatip_gym.method) reaches neither MuJoCo, Gymnasium nor the envs."""
    mods, g = _graph()
    seen, todo = set(), [m for m in mods if m.startswith("hexatip_gym.method")]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        assert not m.startswith(("hexatip_gym.sim", "hexatip_gym.envs", "hexatip_gym.baselines")), m
        text = mods[m].read_text()
        for bad in ("import mujoco", "import gymnasium", "from gymnasium"):
            assert bad not in text, f"{m} imports {bad.split()[-1]}"
        todo.extend(g[m])


def test_library_never_imports_a_top_level_baselines():
    for m, p in _modules().items():
        tree = ast.parse(p.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 0:
                assert not (node.module or "").split(".")[0] == "baselines", f"{m} imports baselines"
            if isinstance(node, ast.Import):
                assert all(a.name.split(".")[0] != "baselines" for a in node.names), f"{m} imports baselines"


LIMITS = {"class": 400, "function": 100, "module": 700}


def test_size_limits():
    over = []
    for m, p in _modules().items():
        src = p.read_text()
        if len(src.splitlines()) > LIMITS["module"]:
            over.append(f"module {m}: {len(src.splitlines())} lines")
        for node in ast.walk(ast.parse(src)):
            kind = ("class" if isinstance(node, ast.ClassDef) else
                    "function" if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) else None)
            if kind and node.end_lineno - node.lineno + 1 > LIMITS[kind]:
                over.append(f"{kind} {m}.{node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not over, over


def test_robot_yaml_is_the_one_source_of_the_defaults():
    raw = yaml.safe_load(params.DEFAULT_ROBOT_CONFIG.read_text())
    assert set(raw) == set(params.SECTIONS)
    for sec, cls in params.SECTIONS.items():
        assert set(raw[sec]) == {f.name for f in dataclasses.fields(cls)}, sec
        inst = cls()
        for name, entry in raw[sec].items():
            v = entry["value"]
            assert getattr(inst, name) == (tuple(v) if isinstance(v, list) else v), f"{sec}.{name}"
            assert entry["source"].split(":")[0].split(" ")[0] in ("paper", "calibrated", "assumed", "measured"), \
                f"{sec}.{name}: source must say paper / calibrated / assumed / measured"


def test_configs_are_package_data():
    assert params.CONFIG_DIR.joinpath("robot", "hexapod_5t.yaml").is_file()
    assert (params.CONFIG_DIR / "scenarios" / "paper6.yaml").is_file()
    assert (params.CONFIG_DIR / "method" / "paper.yaml").is_file()


def test_robot_config_changes_the_simulated_weight(tmp_path):
    """A copy of the robot YAML with another body mass, passed as robot_config=, is what the env simulates."""
    raw = yaml.safe_load(params.DEFAULT_ROBOT_CONFIG.read_text())
    raw["robot"]["body_mass"]["value"] = 3400.0
    path = tmp_path / "light.yaml"
    path.write_text(yaml.safe_dump(raw, allow_unicode=True))
    weights = {}
    for key, kw in (("default", {}), ("light", {"robot_config": str(path)})):
        env = gym.make("hexatip_gym/HexapodTip-v0", scenario={"stance": "all", "tilt_peak_deg": -1.0}, **kw)
        env.reset(seed=0)
        for _ in range(25):
            _, _, _, _, info = env.step(hexatip_gym.commands.NOOP)
        weights[key] = float(info["foot_forces"][:, 2].sum())
        env.close()
    g = params.G
    assert weights["default"] == pytest.approx(5000.0 * g, rel=0.01)   # 4.4 t body + 6 × 0.1 t legs, §2.1
    assert weights["light"] == pytest.approx(4000.0 * g, rel=0.01)
    # a single kwarg still overrides a field of the loaded file
    env = gym.make("hexatip_gym/HexapodTip-v0", robot_config=str(path), body_mass=4400.0)
    assert env.unwrapped.robot.body_mass == 4400.0


def test_unknown_names_in_a_robot_yaml_are_refused(tmp_path):
    raw = yaml.safe_load(params.DEFAULT_ROBOT_CONFIG.read_text())
    raw["robot"]["body_mas"] = {"value": 1.0, "source": "assumed: typo"}
    path = tmp_path / "typo.yaml"
    path.write_text(yaml.safe_dump(raw, allow_unicode=True))
    with pytest.raises(TypeError, match="body_mas"):
        gym.make("hexatip_gym/HexapodTip-v0", robot_config=str(path))
