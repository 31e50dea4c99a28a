"""The package's one YAML loader (hexatip_gym._yaml): yaml.safe_load's objects for every shipped file,
and no Python object from a file."""
from pathlib import Path

import pytest
import yaml

from hexatip_gym._yaml import safe_load
from hexatip_gym.params import CONFIG_DIR

SHIPPED = sorted(Path(CONFIG_DIR).rglob("*.yaml")) + sorted(Path(__file__).parents[1].joinpath("docs").rglob("*.yaml"))


def test_there_are_files_to_compare():
    assert len(SHIPPED) >= 20


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.name))
def test_every_shipped_file_loads_to_safe_loads_objects(path):
    text = path.read_text()
    assert safe_load(text) == yaml.safe_load(text)


def test_python_objects_in_a_file_are_refused():
    with pytest.raises(yaml.YAMLError):
        safe_load("x: !!python/object/apply:os.system ['echo hi']")


def test_malformed_yaml_raises_a_yaml_error():
    with pytest.raises(yaml.YAMLError):
        safe_load("a: [1, 2\nb: 3")


def test_scalars_resolve_as_safe_load_resolves_them():
    text = "a: 1e-3\nb: 0.5\nc: yes\nd: null\ne: 2026-12-24\nf: '007'\ng: .inf\nh: 0o17\n"
    assert safe_load(text) == yaml.safe_load(text)
