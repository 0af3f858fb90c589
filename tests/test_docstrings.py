"""Where a user calls in, the docstring says what goes in and what comes out (issue 12).

Every public function of design/ (top-level functions and public methods of public classes; of
design/cli.py only its entry points) and each sim entry point listed below has a numpydoc
`Parameters` section naming every parameter, and a `Returns` section if it returns a value
(`Yields` for a generator). Properties are documented as attributes (numpydoc): a docstring,
no Returns. Read with `ast`, nothing is imported.
"""
import ast
import re

import pytest

from tests.conftest import ROOT

# design/: every module but the entry script; of the command line, the functions a caller uses.
DESIGN_MODULES = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "design").glob("*.py")
                        if p.name != "__main__.py")
DESIGN_ONLY = {"design/cli.py": ("main", "read_model", "report_design")}

# sim/: the entry points, by name. "f" is a top-level function, "C" every public method of
# class C, "C.m" one method.
SIM_ENTRY_POINTS = {
    "sim/loop/plant_design.py": ("design_from_spec",),
    "sim/plant/identification.py": ("identify_plant_record", "record_arrays", "drive"),
    "sim/loop/closed_loop.py": ("run_closed_loop", "metrics"),
    "sim/loop/fast_loop.py": ("run_firmware_loop",),
    "sim/plant/model.py": ("Plant",),
    "sim/plant/scenario.py": ("load_scenario",),
    "sim/experiments/run.py": ("run_command",),
    "sim/experiments/report.py": ("build_report", "yield_summary", "table2_text", "report_markdown", "paper_readings"),
    "sim/experiments/impedance_yield.py": ("yield_trace", "designed_yield", "yield_residual"),
    "sim/experiments/report_figures.py": ("report_figures", "openloop_report_figures"),
    "sim/experiments/figures.py": ("loops_figure", "creep_figure", "load_force_figure"),
    "sim/experiments/openloop.py": ("run_openloop", "record", "cases", "run_cases", "loop_summary", "creep_summary"),
    "sim/loop/tuning.py": ("tune", "tune_both", "ensemble_cost", "cost", "run_cost", "law_controller",
                           "nominal_pid_margins", "margin_shortfall", "at_bounds", "tuned_spec_toml",
                           "pid_constraint_stages", "member_pid_margins"),
    "sim/loop/ensemble.py": ("draw_ensemble", "ensemble_scenarios", "held_out_scenarios", "describe", "linear_stages",
                              "effect_corners"),
    "sim/loop/robustness.py": ("robustness_report", "report_markdown", "smc_robustness", "perturbation_error",
                               "plant_pid_margins", "TracedSmc"),
    "sim/loop/ranges.py": ("simulated_ranges",),
    "sim/loop/corner_loop.py": ("corner_scenario", "oscillation", "growth_rate", "run_corner"),
    "sim/verification/bittrue.py": ("BitTrueSmc.step", "BitTruePid.step", "BitTrueController.step"),
    "sim/verification/a2l_check.py": ("check", "read_image", "field_format", "main"),
    "sim/verification/a2l_image.py": ("build_image", "package_a2l", "main"),
    "sim/loop/firmware.py": ("Firmware", "FirmwareController"),
    "sim/loop/firmware_replay.py": ("clamped_steps", "state_word_limits"),
    "sim/experiments/campaign_file.py": ("load_campaign", "parse_distribution", "parse_vary", "draw_values", "key_seed",
                                         "draw_scenario", "draw_toml", "write_draw", "Vary.draw"),
    "sim/experiments/campaign_run.py": ("install", "FirmwarePlugin", "run_row", "measure", "divergence_reason"),
    "sim/experiments/campaign.py": ("parse_controllers", "run_campaign", "dask_client", "read_journal", "write_results",
                                    "summarize", "summary_text"),
    "sim/experiments/campaign_figures.py": ("campaign_figures",),
    "sim/cli.py": ("main", "parser"),
}

FUNCTIONS = (ast.FunctionDef, ast.AsyncFunctionDef)
UNDERLINE = re.compile(r"^\s*-{3,}\s*$")


def public_functions(tree: ast.Module) -> dict[str, ast.FunctionDef]:
    """Qualified name -> definition: public top-level functions and public methods of public classes."""
    found = {}
    for node in tree.body:
        if isinstance(node, FUNCTIONS) and not node.name.startswith("_"):
            found[node.name] = node
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for item in node.body:
                if isinstance(item, FUNCTIONS) and not item.name.startswith("_"):
                    found[f"{node.name}.{item.name}"] = item
    return found


def selected(tree: ast.Module, names: tuple[str, ...] | None) -> dict[str, ast.FunctionDef]:
    """The public functions, or those that `names` picks (a name nothing matches is an error)."""
    everything = public_functions(tree)
    if names is None:
        return everything
    chosen = {}
    for name in names:
        hits = {q: f for q, f in everything.items() if q == name or q.startswith(f"{name}.")}
        assert hits, f"{name}: no such public function or class (update the list in this test)"
        chosen.update(hits)
    return chosen


def _decorators(func: ast.FunctionDef) -> set[str]:
    names = set()
    for d in func.decorator_list:
        target = d.func if isinstance(d, ast.Call) else d
        names.add(target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", ""))
    return names


def _own_nodes(func: ast.FunctionDef):
    """Nodes of the function's body, not of functions, lambdas or classes defined inside it."""
    stack = list(func.body)
    while stack:
        node = stack.pop()
        yield node
        if not isinstance(node, (*FUNCTIONS, ast.Lambda, ast.ClassDef)):
            stack.extend(ast.iter_child_nodes(node))


def returns_value(func: ast.FunctionDef) -> bool:
    return any(isinstance(n, ast.Return) and n.value is not None
               and not (isinstance(n.value, ast.Constant) and n.value.value is None) for n in _own_nodes(func))


def is_generator(func: ast.FunctionDef) -> bool:
    return any(isinstance(n, (ast.Yield, ast.YieldFrom)) for n in _own_nodes(func))


def parameters(func: ast.FunctionDef, method: bool) -> list[str]:
    a = func.args
    names = [p.arg for p in (*a.posonlyargs, *a.args)]
    if method and "staticmethod" not in _decorators(func) and names and names[0] in ("self", "cls"):
        names = names[1:]
    names += [p.arg for p in a.kwonlyargs]
    names += [p.arg for p in (a.vararg, a.kwarg) if p is not None]
    return names


def sections(doc: str) -> dict[str, list[str]]:
    """numpydoc sections: a title line underlined with dashes, up to the next one."""
    lines = doc.splitlines()
    found, current = {}, None
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and line.strip() and UNDERLINE.match(lines[i + 1]):
            current = line.strip()
            found[current] = []
        elif current is not None and not UNDERLINE.match(line):
            found[current].append(line)
    return found


def documented_parameters(section: list[str]) -> set[str]:
    """Names on the entry lines ("x : float", "x, y : float", "*args") of a Parameters section."""
    entries = [line for line in section if line.strip()]
    if not entries:
        return set()
    indent = min(len(line) - len(line.lstrip()) for line in entries)
    names = set()
    for line in entries:
        if len(line) - len(line.lstrip()) == indent:
            names.update(n.strip().lstrip("*") for n in line.split(" :")[0].split(","))
    return names


def problems(name: str, func: ast.FunctionDef) -> list[str]:
    """What the docstring of `name` lacks; empty when it is complete."""
    doc = ast.get_docstring(func)
    if not doc:
        return [f"{name}: no docstring"]
    if "property" in _decorators(func) or "cached_property" in _decorators(func):
        return []  # documented as an attribute: a line with its unit, no Returns
    found, wrong = sections(doc), []
    params = parameters(func, "." in name)
    if params:
        if "Parameters" not in found:
            wrong.append(f"{name}: no Parameters section (for {', '.join(params)})")
        else:
            missing = [p for p in params if p not in documented_parameters(found["Parameters"])]
            if missing:
                wrong.append(f"{name}: Parameters does not document {', '.join(missing)}")
    if is_generator(func):
        if "Yields" not in found:
            wrong.append(f"{name}: a generator without a Yields section")
    elif returns_value(func) and "Returns" not in found:
        wrong.append(f"{name}: returns a value but has no Returns section")
    return wrong


def module_problems(path: str, names: tuple[str, ...] | None) -> list[str]:
    tree = ast.parse((ROOT / path).read_text())
    return [f"{path}:{func.lineno} {message}" for name, func in selected(tree, names).items()
            for message in problems(name, func)]


CASES = [(p, DESIGN_ONLY.get(p)) for p in DESIGN_MODULES] + list(SIM_ENTRY_POINTS.items())


@pytest.mark.parametrize("path, names", CASES, ids=[p for p, _ in CASES])
def test_public_functions_document_parameters_and_returns(path, names):
    wrong = module_problems(path, names)
    assert not wrong, "docstrings lack numpydoc sections:\n  " + "\n  ".join(wrong)


SEEDED = '''
class Stage:
    @property
    def stroke(self) -> float:
        """Stroke (m)."""
        return 1.0

    def move(self, x: float, *, fast: bool = False) -> float:
        """Move.

        Parameters
        ----------
        x : float
            Position (m).

        Returns
        -------
        float
            Where it went (m).
        """
        return x

    def _hidden(self):
        return 1


def no_return(path):
    """Write.

    Parameters
    ----------
    path : str
        Where.
    """
    def inner():
        return 1


def lacks_returns(x):
    """Square.

    Parameters
    ----------
    x : float
        Value.
    """
    return x * x


def lacks_parameters(x, y=None):
    """Sum."""
    return None


def counts():
    """Numbers.

    Returns
    -------
    int
    """
    yield 1
'''


def test_the_check_names_each_missing_section():
    tree = ast.parse(SEEDED)
    found = public_functions(tree)
    assert set(found) == {"Stage.stroke", "Stage.move", "no_return", "lacks_returns", "lacks_parameters", "counts"}
    wrong = {name: problems(name, func) for name, func in found.items()}
    assert wrong == {
        "Stage.stroke": [],
        "Stage.move": ["Stage.move: Parameters does not document fast"],
        "no_return": [],  # the inner function's return is not its own
        "lacks_returns": ["lacks_returns: returns a value but has no Returns section"],
        "lacks_parameters": ["lacks_parameters: no Parameters section (for x, y)"],
        "counts": ["counts: a generator without a Yields section"],
    }


def test_every_listed_sim_entry_point_exists():
    for path, names in SIM_ENTRY_POINTS.items():
        selected(ast.parse((ROOT / path).read_text()), names)  # asserts each name is found
