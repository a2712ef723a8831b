"""The policy registry: built-ins, register(), entry points of group pace_twin.policies, module:attr paths,
and clear errors for what is not a policy."""

import importlib
import sys
import textwrap

import pytest

from pace_twin.cli import main
from pace_twin.exceptions import ModelError
from pace_twin.policies import (
    ENTRY_POINT_GROUP,
    ExplicitQuery,
    Oracle,
    available,
    evaluate,
    make,
    policy_fingerprint,
    register,
    resolve,
)

PLUGIN = '''
class AlwaysAssist:
    """Assists at every decision point."""

    env_kwargs = {"phase": False}

    def __init__(self, name="always-assist"):
        self.name = name

    def reset(self, seed=None):
        pass

    def act(self, observation, info):
        return 1


def not_a_policy():
    return 42
'''


@pytest.fixture
def plugin_module(tmp_path, monkeypatch):
    """A module ``always_assist_plugin`` on sys.path, and a distribution declaring it as the entry point
    ``always-assist`` of group pace_twin.policies (a .dist-info folder beside it)."""
    (tmp_path / "always_assist_plugin.py").write_text(textwrap.dedent(PLUGIN))
    dist = tmp_path / "always_assist_plugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: always-assist-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nalways-assist = always_assist_plugin:AlwaysAssist\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    yield "always_assist_plugin"
    sys.modules.pop("always_assist_plugin", None)


def test_builtins_resolve_and_build():
    assert available()[:5] == ("explicit", "no-phase", "pace-eu", "pace", "oracle")
    assert isinstance(make("explicit"), ExplicitQuery)
    assert make("oracle", lam=2.0).lam == 2.0 and resolve("oracle") is Oracle
    with pytest.raises(ModelError, match="policy 'explicit': bad parameters"):
        make("explicit", lam=1.0)
    with pytest.raises(ModelError, match="policy 'pace': bad parameters"):
        make("pace", lr=1.0)
    with pytest.raises(ModelError, match="unknown name 'nope'.*module:attr"):
        resolve("nope")


def test_an_entry_point_is_listed_built_and_fingerprinted(plugin_module):
    assert "always-assist" in available()
    policy = make("always-assist")
    assert policy.name == "always-assist" and policy.act(None, {}) == 1
    assert len(policy_fingerprint("always-assist")) == 16 and policy_fingerprint("pace") == ""


def test_a_module_attr_path_runs_in_evaluation(plugin_module):
    policy = make(f"{plugin_module}:AlwaysAssist", name="mine")
    assert policy.name == "mine"
    result = evaluate([f"{plugin_module}:AlwaysAssist"], [0, 1], "train", progress=False)
    assert result.summary["always-assist"]["n"] == 2


def test_register_adds_a_name(plugin_module):
    module = importlib.import_module(plugin_module)
    register("always-assist-registered", module.AlwaysAssist)
    try:
        assert "always-assist-registered" in available()
        assert make("always-assist-registered").act(None, {}) == 1
        with pytest.raises(ModelError, match="already registered"):
            register("always-assist-registered", Oracle)
    finally:
        from pace_twin.policies import registry

        registry._REGISTRY.pop("always-assist-registered")
    with pytest.raises(ModelError, match="without ':'"):
        register("a:b", Oracle)


def test_what_is_not_a_policy_is_refused_with_its_name(plugin_module):
    with pytest.raises(ModelError, match="returned int, which lacks reset, act"):
        make(f"{plugin_module}:not_a_policy")
    with pytest.raises(ModelError, match="has no attribute 'Nope'"):
        resolve(f"{plugin_module}:Nope")
    with pytest.raises(ModelError, match="not a policy class or factory function"):
        resolve("builtins:len")


def test_the_commands_take_a_plugin_policy(plugin_module, tmp_path, capsys):
    assert main(["eval", "--policies", f"{plugin_module}:AlwaysAssist,explicit", "--seeds", "2", "--out",
                 str(tmp_path / "eval"), "--no-progress"]) == 0
    assert main(["eval", "--policies", "nope", "--seeds", "2", "--out", str(tmp_path / "bad"),
                 "--no-progress"]) == 2
    assert "unknown name 'nope'" in capsys.readouterr().err


def test_bench_plans_a_plugin_policy_keyed_by_its_code(plugin_module):
    from pace_twin.bench import assembly
    from pace_twin.bench.suites import suite_config

    spec = f"{plugin_module}:AlwaysAssist"
    cells = [c for c in assembly.plan(suite_config("assembly", policies=("explicit", spec), seeds=2))
             if c.params["policy"] == spec]
    assert cells and all(len(c.params["policy_key"]) == 16 for c in cells)
    with pytest.raises(ValueError, match="--policy nope: policy: unknown name 'nope'"):
        suite_config("assembly", policies=("explicit", "nope"))
