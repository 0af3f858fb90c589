"""The layout shows the data flow: an import contract (design <- codegen <- sim), no import
hidden inside a function to dodge a cycle, and docs that point at files that exist."""
import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"
PACKAGES = ("design", "codegen", "sim")
# Function-level imports that stay, and why: none of them breaks a cycle.
LAZY_IMPORTS = {
    ("design/pi_identification.py", "casadi"): "casadi takes about a second to import; only the casadi solver needs it",
    ("design/pi_identification.py", "scipy.optimize"): "the scipy cross-check solver only",
    ("codegen/fmu.py", "fmpy"): "a dev dependency (its FMI headers); only building an FMU needs it",
    ("sim/experiments/openloop.py", "sim.experiments.figures"): "matplotlib, only when drawing",
}


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(LINT_IMPORTS), "--config", str(root / "pyproject.toml"), "--no-cache"], cwd=root,
                          capture_output=True, text=True, env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})


def broke(done: subprocess.CompletedProcess, contract: str, edge: str) -> bool:
    """Whether lint-imports failed on `contract`, naming the import `edge` ("a.b -> c.d")."""
    return (done.returncode != 0 and f"\n{contract} BROKEN\n" in done.stdout
            and f"\n- {edge} (l." in done.stdout)


def test_the_layers_contract_holds():
    done = lint_imports(ROOT)
    assert done.returncode == 0 and "0 broken" in done.stdout, done.stdout[-3000:] + done.stderr[-2000:]


LAYERS = "Layers: sim on codegen on design"
INSIDE_SIM = "Layers inside sim: experiments on verification on loop on plant"


@pytest.mark.parametrize("module, line, contract, edge", [
    # design may not see the plant
    ("design/laws.py", "import sim.plant.model", LAYERS, "design.laws -> sim.plant.model"),
    # nor codegen
    ("codegen/generate.py", "from sim.loop import closed_loop", LAYERS, "codegen.generate -> sim.loop.closed_loop"),
    # nor the plant the loop
    ("sim/plant/model.py", "from sim.loop.closed_loop import SIGNALS", INSIDE_SIM, "sim.plant.model -> sim.loop.closed_loop"),
])
def test_a_seeded_upward_import_breaks_the_contract(tmp_path, module, line, contract, edge):
    for name in PACKAGES:
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    path = tmp_path / module
    path.write_text(path.read_text().replace("from __future__ import annotations\n",
                                             f"from __future__ import annotations\n\n{line}\n", 1))
    done = lint_imports(tmp_path)
    assert broke(done, contract, edge), done.stdout[-3000:] + done.stderr[-2000:]


def test_the_broken_contract_check_wants_the_contract_and_the_edge():
    """A failed run that breaks nothing ("0 broken", which "BROKEN" in the upper-cased output
    matched), or breaks another contract or edge, is not the seeded edge."""
    def run(stdout):
        return subprocess.CompletedProcess([], 1, stdout, "")

    other = f"\n{INSIDE_SIM} BROKEN\n\n- sim.plant.model -> sim.loop.closed_loop (l.25)\n"
    assert not broke(run(f"\n{LAYERS} KEPT\n\nContracts: 2 kept, 0 broken.\n"), LAYERS, "design.laws -> sim.plant.model")
    assert not broke(run(other), LAYERS, "sim.plant.model -> sim.loop.closed_loop")
    assert not broke(run(other), INSIDE_SIM, "design.laws -> sim.plant.model")
    assert broke(run(other), INSIDE_SIM, "sim.plant.model -> sim.loop.closed_loop")


def function_level_imports() -> set[tuple[str, str]]:
    found = set()
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            tree = ast.parse(path.read_text())
            for func in ast.walk(tree):
                if isinstance(func, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    for node in ast.walk(func):
                        if isinstance(node, ast.Import):
                            found.update((str(path.relative_to(ROOT)), a.name) for a in node.names)
                        elif isinstance(node, ast.ImportFrom):
                            found.add((str(path.relative_to(ROOT)), "." * node.level + (node.module or "")))
    return found


def test_no_import_hides_inside_a_function():
    assert function_level_imports() == set(LAZY_IMPORTS)


# A path in backquotes that starts at a top-level folder of the project.
DOC_PATH = re.compile(r"`((?:design|codegen|sim|firmware_c|tests|docs|data|\.ci)/[\w./*-]*)`")


@pytest.mark.parametrize("doc", ["README.md", "firmware_c/README.md", *[f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md")]])
def test_the_docs_point_at_files_that_exist(doc):
    text = (ROOT / doc).read_text()
    bases = {ROOT, (ROOT / doc).parent}  # from the project's root, or from the doc's own folder

    def exists(p):
        return any(list(base.glob(p)) if "*" in p else (base / p).exists() for base in bases)

    missing = [p for p in DOC_PATH.findall(text) if not exists(p)]
    assert not missing, f"{doc} names files that do not exist: {missing}"


def test_the_doc_check_sees_references_and_catches_a_stale_one(tmp_path):
    assert len(DOC_PATH.findall((ROOT / "README.md").read_text())) > 10
    stale = "see `sim/verify.py` and `design/specs/default.toml`"
    assert DOC_PATH.findall(stale) == ["sim/verify.py", "design/specs/default.toml"]
    assert not (ROOT / "sim/verify.py").exists()
