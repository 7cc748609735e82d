"""The package's layers: a layer imports only the layers below it (import-linter's contracts in pyproject.toml)."""

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def lint_imports(source_root: Path) -> subprocess.CompletedProcess:
    """import-linter's check of the package under ``source_root`` against the repository's contracts."""
    if not LINT_IMPORTS.exists():
        pytest.fail("import-linter is not installed: pip install -e '.[test]'")
    return subprocess.run([str(LINT_IMPORTS), "--config", str(ROOT / "pyproject.toml"), "--no-cache"],
                          cwd=source_root, env={"PYTHONPATH": str(source_root), "PATH": "/usr/bin:/bin"},
                          capture_output=True, text=True)


def test_the_package_keeps_its_layers():
    result = lint_imports(ROOT)
    assert result.returncode == 0, result.stdout[-3000:]
    assert "0 broken" in result.stdout


@pytest.mark.parametrize("module, imported", [
    ("maps/floorplan.py", "swarm_clean.interfaces.cli"),  # the bottom reaching for the top
    ("task/features/marks.py", "swarm_clean.task.cleaning"),  # a feature reaching past its protocol
])
def test_an_import_from_below_breaks_the_contract(tmp_path, module, imported):
    copy = tmp_path / "swarm_clean"
    shutil.copytree(ROOT / "swarm_clean", copy, ignore=shutil.ignore_patterns("__pycache__"))
    target = copy / module
    target.write_text(target.read_text() + f"\nimport {imported}  # noqa\n")
    result = lint_imports(tmp_path)
    assert result.returncode != 0 and "BROKEN" in result.stdout
    assert f"swarm_clean.{module[:-3].replace('/', '.')} -> {imported}" in result.stdout


def test_no_module_outgrows_one_screenful_of_purpose():
    sizes = {path.relative_to(ROOT): len(path.read_text().splitlines()) for path in (ROOT / "swarm_clean").rglob("*.py")}
    assert {str(path): n for path, n in sizes.items() if n > 460} == {}


def test_the_cleaning_task_stays_a_lifecycle_of_at_most_150_lines():
    tree = ast.parse((ROOT / "swarm_clean" / "task" / "cleaning.py").read_text())
    (task,) = [node for node in tree.body if isinstance(node, ast.ClassDef) and node.name == "CleaningTask"]
    assert task.end_lineno - task.lineno + 1 <= 150
