"""Every import points down the layers (docs/architecture.md), and the packages form no cycle.

Reads every module of ``pace_twin`` with ``ast`` (module-level and function-level imports alike, so a
lazy import does not hide an upward arrow) and maps it to its layer. The few upward imports that remain
are listed in ``UPWARD_EXCEPTIONS`` with the reason; the test fails when one of them goes away too, so
the list stays true.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pace_twin

PACKAGE = Path(pace_twin.__file__).parent

#: Lowest first. ``foundation``: helpers with no domain knowledge; ``cli``: the command line, on top.
LAYERS = ("foundation", "dtw", "tasks", "data", "estimators", "twin", "view", "envs", "policies", "render",
          "live", "bench", "cli")
FOUNDATION = ("exceptions", "files", "stats", "userdata", "plugins", "provenance", "assets", "lazy")
CLI = ("cli", "cli_options", "__main__")

#: (importer, imported) -> why it is still there.
UPWARD_EXCEPTIONS = {
    ("pace_twin", "pace_twin.envs"):
        "importing pace_twin registers the Gymnasium ids (gym.register_envs(pace_twin)); envs/__init__ then "
        "loads only its registration (entry-point strings), its spaces and tasks",
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = ["pace_twin", *path.relative_to(PACKAGE).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _is_module(name: str) -> bool:
    return name in MODULES or (PACKAGE.joinpath(*name.split(".")[1:])).is_dir()


def imports(module: str, path: Path) -> set[str]:
    """The ``pace_twin`` modules (or packages) that ``module`` imports anywhere in its source."""
    is_package = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:  # ``from pace_twin import cli`` imports the module pace_twin.cli
                found.add(f"{target}.{a.name}" if _is_module(f"{target}.{a.name}") else target)
    return {name for name in found if name == "pace_twin" or name.startswith("pace_twin.")}


def layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "foundation"  # the root: __version__ (its one import of envs is an exception above)
    if parts[1] in CLI or parts[-1] == "cli":
        return "cli"
    if parts[1] in FOUNDATION:
        return "foundation"
    assert parts[1] in LAYERS, f"{module}: package {parts[1]!r} has no layer; place it in LAYERS or FOUNDATION"
    return parts[1]


def package(module: str) -> str:
    """The node of the package graph: the top-level package, or ``cli`` for the command-line modules."""
    parts = module.split(".")
    if len(parts) == 1:
        return "pace_twin"
    return "cli" if layer(module) == "cli" else parts[1]


EDGES = {(m, t) for m, path in MODULES.items() for t in imports(m, path)}


def test_every_module_is_parsed_and_placed():
    assert len(MODULES) > 100
    for module in MODULES:
        layer(module)
    assert layer("pace_twin.twin.cli") == "cli" and layer("pace_twin.cli_options") == "cli"
    assert ("pace_twin.policies.twin", "pace_twin.envs.twin_env") in EDGES  # function-level imports count


def test_no_import_points_up():
    up = sorted((m, t) for m, t in EDGES if LAYERS.index(layer(t)) > LAYERS.index(layer(m)))
    unexpected = [f"{m} -> {t}" for m, t in up if (m, t) not in UPWARD_EXCEPTIONS]
    assert not unexpected, "imports pointing up a layer:\n" + "\n".join(unexpected)
    gone = sorted(set(UPWARD_EXCEPTIONS) - set(up))
    assert not gone, f"listed as exceptions but no longer imported (remove them from the list): {gone}"


def test_the_twin_knows_no_environment_or_policy():
    for m, t in EDGES:
        if layer(m) == "twin":
            assert layer(t) not in ("envs", "policies", "render", "live", "bench"), f"{m} -> {t}"


def test_drawing_a_frame_needs_no_domain_package():
    """The environments' rgb_array rendering comes from pace_twin.view, which imports only foundation
    helpers (the GL choice, MuJoCo's renderer, OpenCV's HUD): nothing of episodes, policies or video."""
    from_view = {t for m, t in EDGES if layer(m) == "view" and layer(t) != "view"}
    assert all(layer(t) == "foundation" for t in from_view), from_view
    assert ("pace_twin.envs.twin_env", "pace_twin.view") in EDGES


def test_no_package_level_cycles():
    graph: dict[str, set[str]] = {}
    for m, t in EDGES:
        if (m, t) in UPWARD_EXCEPTIONS or package(m) == package(t):
            continue
        graph.setdefault(package(m), set()).add(package(t))
    state: dict[str, int] = {}  # 1 on the current path, 2 finished
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            assert state.get(nxt) != 1, "package cycle: " + " -> ".join(path[path.index(nxt):] + [nxt])
            if nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)

