"""vortex_common.config: finding and reading the YAML files. Hostile files (an alias bomb, deep
nesting, binary data, a huge file) are refused in one line that names the file, quickly."""
from __future__ import annotations

import time

import pytest

from vortex_common.config import MAX_YAML_DEPTH, ConfigError, load_yaml


def billion_laughs() -> str:
    """Nine levels of nine aliases each: 9**9 = 387 million strings once expanded."""
    text = 'a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n'
    prev = "a"
    for name in "bcdefghi":
        text += f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]\n"
        prev = name
    return text


@pytest.mark.parametrize("content, words", [
    (billion_laughs(), "aliases"),
    ("a: " + "[" * 3000 + "]" * 3000 + "\n", "not valid YAML"),            # libyaml's own cap
    ("".join(" " * i + f"k{i}:\n" for i in range(3000)), "nested deeper"),
    (bytes(range(256)) * 8, "not a UTF-8 text file"),
    (b"waypoints: [[0, 0]]\n\0\0\0", "NUL"),
    ("waypoints: [[0, 0]\n", "not valid YAML"),
    ("- 1\n- 2\n", "expected a mapping"),
])
def test_hostile_files_are_refused_naming_the_file(tmp_path, content, words):
    p = tmp_path / "scenario.yaml"
    (p.write_bytes if isinstance(content, bytes) else p.write_text)(content)
    t0 = time.monotonic()
    with pytest.raises(ConfigError) as err:
        load_yaml(p)
    took = time.monotonic() - t0
    msg = str(err.value)
    assert msg.startswith(str(p)) and words in msg and "\n" not in msg, msg
    print(f"{words}: refused in {took * 1e3:.0f} ms")


def test_nesting_at_the_limit_is_read(tmp_path):
    p = tmp_path / "deep.yaml"
    p.write_text("".join(" " * i + f"k{i}:\n" for i in range(MAX_YAML_DEPTH - 1)) + " " * 31 + "x: 1\n")
    data = load_yaml(p)
    for i in range(MAX_YAML_DEPTH - 1):
        data = data[f"k{i}"]
    assert data == {"x": 1}


def test_an_anchor_without_an_alias_and_a_missing_file(tmp_path):
    p = tmp_path / "a.yaml"
    p.write_text("a: &x [1, 2]\n")
    assert load_yaml(p) == {"a": [1, 2]}
    with pytest.raises(ConfigError, match="cannot read"):
        load_yaml(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="cannot read"):
        load_yaml(tmp_path)                                            # a directory
