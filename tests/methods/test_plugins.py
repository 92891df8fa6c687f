"""Plugin loading (methods/framework/plugins.py, registry.py): discovery, the interface check,
clear errors."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest
from _plugin_sources import MISBEHAVING, sandbox_registry, write_plugin

from ikbench.methods.framework import registry
from ikbench.methods.framework.plugins import (
    ENTRY_POINT_GROUP,
    ENV_VAR,
    PluginError,
    load_plugins,
    plugins_from_environment,
)

__all__ = ("sandbox_registry",)  # the fixture, used by name

pytestmark = pytest.mark.usefixtures("sandbox_registry")

MISBEHAVING_NAMES = [
    "plugin_fine",
    "plugin_raises",
    "plugin_wrong_size",
    "plugin_not_finite",
    "plugin_not_a_result",
]


def test_a_file_plugin_registers_every_method_class_it_defines(tmp_path: Path) -> None:
    path = write_plugin(tmp_path, "misbehaving", MISBEHAVING)
    names = load_plugins([str(path)], entry_points=False)
    assert sorted(names) == sorted(MISBEHAVING_NAMES)
    for name in names:
        assert str(path.resolve()) in registry.method_origin(name)
    assert registry.method_origin("spring_zeta") == ""  # built-ins have no plugin
    assert load_plugins([str(path)], entry_points=False) == names  # idempotent


def test_an_importable_module_with_an_explicit_list(tmp_path, monkeypatch) -> None:
    source = MISBEHAVING + "\nIKBENCH_METHODS = [Fine]\n"
    write_plugin(tmp_path, "explicit_plugin_mod", source)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert load_plugins(["explicit_plugin_mod"], entry_points=False) == ["plugin_fine"]
    assert "plugin_raises" not in registry.registered_methods()
    assert registry.method_origin("plugin_fine") == "module 'explicit_plugin_mod'"


def test_the_environment_variable_is_split_on_pathsep(tmp_path, monkeypatch) -> None:
    a = write_plugin(tmp_path, "a", MISBEHAVING + "\nIKBENCH_METHODS = [Fine]\n")
    b = write_plugin(tmp_path, "b", MISBEHAVING + "\nIKBENCH_METHODS = [Raises]\n")
    monkeypatch.setenv(ENV_VAR, f"{a}{os.pathsep} {b}{os.pathsep}")
    assert plugins_from_environment() == [str(a), str(b)]
    assert load_plugins(entry_points=False) == ["plugin_fine", "plugin_raises"]


@pytest.mark.parametrize(
    ("source", "fragment"),
    [
        ("raise ImportError('missing dependency xyz')", "failed to import: ImportError: missing"),
        ("x = 1 +", "failed to import: SyntaxError"),
        ("X = 1", "defines no method"),
        ("IKBENCH_METHODS = [42]", "is not a class"),
        (
            "class M:\n    name = ''\n    parameters = {}\n    def solve(self, p): ...\n",
            "no method name",
        ),
        (
            "class M:\n    name = 'a:b'\n    parameters = {}\n    def solve(self, p): ...\n",
            "may not contain",
        ),
        (
            "class M:\n    name = 'm'\n    parameters = 3\n    solve = 1\nIKBENCH_METHODS = [M]",
            "must be a mapping",
        ),
        ("class M:\n    name = 'm'\n    parameters = {}\n    solve = None\n", "no solve"),
        (
            "class M:\n    name = 'm'\n    parameters = {'gain': 1.0}\n"
            "    def __init__(self): ...\n    def solve(self, p): ...\n",
            "constructor must accept the declared parameters (gain)",
        ),
        (
            "class M:\n    name = 'spring_zeta'\n    parameters = {}\n    solve = print\n",
            "'spring_zeta' already exists (built-in method",
        ),
    ],
)
def test_bad_plugins_get_an_error_naming_the_plugin(tmp_path, source, fragment) -> None:
    path = write_plugin(tmp_path, "bad_plugin", textwrap.dedent(source))
    before = registry.registered_methods()
    with pytest.raises(PluginError) as info:
        load_plugins([str(path)], entry_points=False)
    message = str(info.value)
    assert str(path.resolve()) in message
    assert fragment in message
    assert registry.registered_methods().keys() == before.keys()


def test_a_missing_module_or_file_names_the_plugin(tmp_path: Path) -> None:
    with pytest.raises(PluginError, match="plugin module 'no_such_ikbench_plugin' failed"):
        load_plugins(["no_such_ikbench_plugin"], entry_points=False)
    with pytest.raises(PluginError, match=r"nope\.py' failed to import: no such file"):
        load_plugins([str(tmp_path / "nope.py")], entry_points=False)


def test_two_plugins_with_the_same_method_name_clash(tmp_path: Path) -> None:
    first = write_plugin(tmp_path, "first", MISBEHAVING)
    second = write_plugin(tmp_path, "second", MISBEHAVING)
    load_plugins([str(first)], entry_points=False)
    with pytest.raises(PluginError) as info:
        load_plugins([str(second)], entry_points=False)
    assert str(second.resolve()) in str(info.value)  # the newcomer is named ...
    assert str(first.resolve()) in str(info.value)  # ... and the plugin it clashes with


def _dist_info(site: Path, name: str, entry_points: str) -> None:
    """A minimal installed distribution: METADATA and entry_points.txt."""
    info = site / f"{name.replace('-', '_')}-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\n{entry_points}\n")


def test_entry_points_load_classes_and_modules(tmp_path, monkeypatch) -> None:
    site = tmp_path / "site"
    site.mkdir()
    write_plugin(site, "ep_plugin_mod", MISBEHAVING + "\nIKBENCH_METHODS = [Fine, Raises]\n")
    _dist_info(site, "ep-class", "fine = ep_plugin_mod:Fine")
    _dist_info(site, "ep-module", "both = ep_plugin_mod")
    monkeypatch.syspath_prepend(str(site))
    names = load_plugins()
    assert set(names) >= {"plugin_fine", "plugin_raises"}
    origins = {registry.method_origin(name) for name in ("plugin_fine", "plugin_raises")}
    assert "entry point 'both = ep_plugin_mod' of ep-module 1.0" in origins
    assert registry.method_origin("plugin_fine") in {
        "entry point 'fine = ep_plugin_mod:Fine' of ep-class 1.0",
        "entry point 'both = ep_plugin_mod' of ep-module 1.0",
    }  # the same class through two entry points is one method


def test_a_broken_entry_point_names_its_distribution(tmp_path, monkeypatch) -> None:
    site = tmp_path / "site"
    site.mkdir()
    _dist_info(site, "ep-broken", "gone = ep_missing_module_xyz:Method")
    monkeypatch.syspath_prepend(str(site))
    with pytest.raises(PluginError, match=r"entry point 'gone = .*' of ep-broken 1\.0 failed"):
        load_plugins()
