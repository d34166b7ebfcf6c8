"""The layering rules of the code, as import checks over every module (docs/architecture.md).

1. The simulator core (``envs/hfo``: params, state, physics, referee, simulator, geometry,
   allocator, autograd_free) imports no behaviour, skill, feature, action, env, render or tool
   module, and neither torchrl nor tensordict.
2. ``skills``, ``features`` and ``behaviors/**`` import no action, env, render or tool module.
3. ``envs/**`` never imports ``plastic_torch``.
4. ``plastic_torch/**`` outside the joining layer ``plastic_torch/app/**`` never imports
   ``envs``; nothing outside ``plastic_torch/app`` imports ``plastic_torch.app``.
5. ``envs/hfo/tools/**`` is imported only by ``plastic_torch/app/**`` (and tests).
6. No package module imports from ``studies`` or ``runs``.

Every ``import`` counts, at module level or inside a function.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).parents[1]
PACKAGES = ("envs", "plastic_torch")
CORE = (
    "params",
    "state",
    "physics",
    "referee",
    "simulator",
    "geometry",
    "allocator",
    "autograd_free",
)
BEHAVIOUR = ("skills", "features", "actions", "behaviors", "env", "env_fastpath", "render")
NOT_BELOW_BEHAVIOUR = ("actions", "env", "env_fastpath", "render", "tools", "reference_agents")


def imports(path: Path, module: str) -> list[list[str]]:
    """Per import statement of a file, the absolute names it may bring in (``from a import b``:
    ``a`` and ``a.b``, since ``b`` may be a module; relative imports resolved)."""
    statements: list[list[str]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            statements += [[alias.name] for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = module.split(".")[: -node.level]
                base = ".".join([*parent, base] if base else parent)
            statements.append([base, *(f"{base}.{alias.name}" for alias in node.names)])
    return statements


def _module(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = [*parts[:-1], "__init__"]  # relative imports resolve from the package
    return ".".join(parts)


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def violations(root: Path) -> list[str]:
    """Every broken rule in the packages under ``root``, one line each."""
    found = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            module = _module(path, root)
            where = path.relative_to(root).as_posix()
            for names in imports(path, module):
                broken = {rule: name for name in names for rule in _rules(module, name)}
                found += [f"{where} imports {name}: {rule}" for rule, name in broken.items()]
    return found


def _rules(module: str, name: str) -> list[str]:
    broken = []
    hfo = "envs.hfo"
    in_core = any(_under(module, f"{hfo}.{m}") for m in CORE)
    if in_core and (
        any(_under(name, f"{hfo}.{m}") for m in (*BEHAVIOUR, "tools", "reference_agents"))
        or _under(name, "torchrl")
        or _under(name, "tensordict")
    ):
        broken.append("the simulator core imports no behaviour, env, tool, torchrl or tensordict")
    below = any(_under(module, f"{hfo}.{m}") for m in ("skills", "features", "behaviors"))
    if below and any(_under(name, f"{hfo}.{m}") for m in NOT_BELOW_BEHAVIOUR):
        broken.append("skills, features and behaviours import no action, env, render or tool")
    if _under(module, "envs") and _under(name, "plastic_torch"):
        broken.append("envs never imports plastic_torch")
    in_app = _under(module, "plastic_torch.app")
    if _under(module, "plastic_torch") and not in_app:
        if _under(name, "envs"):
            broken.append("plastic_torch outside plastic_torch.app never imports envs")
        if _under(name, "plastic_torch.app"):
            broken.append("nothing outside plastic_torch.app imports it")
    if _under(name, f"{hfo}.tools") and not in_app and not _under(module, f"{hfo}.tools"):
        broken.append("envs.hfo.tools is imported only by plastic_torch.app and tests")
    if _under(name, "studies") or _under(name, "runs"):
        broken.append("no package imports from studies or runs")
    return broken


def test_the_code_keeps_its_layering_rules():
    assert violations(REPO) == []


@pytest.mark.parametrize(
    ("file", "line", "rule"),
    [
        ("envs/hfo/physics.py", "from envs.hfo.behaviors import STYLES", "simulator core"),
        ("envs/hfo/referee.py", "import tensordict", "simulator core"),
        ("envs/hfo/skills.py", "from envs.hfo.env import make_env", "skills, features"),
        ("envs/hfo/behaviors/x.py", "from ..actions import ActionSet", "skills, features"),
        ("envs/hfo/env.py", "from plastic_torch.fqi import FQIConfig", "envs never imports"),
        ("plastic_torch/fqi.py", "from envs.hfo.state import Status", "outside plastic_torch.app"),
        ("plastic_torch/x.py", "import plastic_torch.app.cli", "nothing outside"),
        ("envs/hfo/env.py", "from envs.hfo.tools import bench", "envs.hfo.tools"),
        ("plastic_torch/app/x.py", "from studies.fourth_attacker import study", "studies or runs"),
    ],
)
def test_a_forbidden_import_is_found(tmp_path, file, line, rule):
    path = tmp_path / file
    path.parent.mkdir(parents=True)
    path.write_text(f"def f():\n    {line}\n")  # inside a function counts too
    (found,) = violations(tmp_path)
    assert found.startswith(f"{file} imports ") and rule in found


def test_allowed_imports_are_not_flagged(tmp_path):
    for file, line in (
        ("plastic_torch/app/task.py", "from envs.hfo.env import make_env"),
        ("plastic_torch/app/tools.py", "from envs.hfo.tools.bench import run_suite"),
        ("envs/hfo/env.py", "from envs.hfo.behaviors import ScriptedTeam"),
        ("envs/hfo/tools/sanity.py", "from envs.hfo.tools.kick_outcomes import OUTCOMES"),
    ):
        path = tmp_path / file
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(line + "\n")
    assert violations(tmp_path) == []
