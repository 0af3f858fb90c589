"""The proposed law tuned under its certificate (issue 25, step 5): the law's own stage model,
the search's corner margins checked against the certifier's, and the certified spec."""
import numpy as np
import pytest

from codegen.generate import generate
from sim.loop.plant_design import design_from_spec
from sim.plant.identification import identify_plant_record
from sim.verification.vectors import random_extreme_records
from tests.conftest import compile_library
from tests.test_bitexact import assert_bit_exact, build_runner

from design import certify
from design.certified_tuning import CornerSet, candidate, low_frequency_sensitivity, tuned_values
from design.cli import main as design_main
from design.pipeline import law_sections
from design.spec import load_spec
from design.uncertainty import corners


@pytest.fixture(scope="module")
def search_corners(default_spec):
    return CornerSet.of(default_spec)


def test_the_laws_stage_model_is_the_spec_stage_times_the_factors(default_spec):
    spec = default_spec.replace(tuned={"model_mass_factor": 2.0, "model_damping_factor": 0.5, "model_stiffness_factor": 4.0})
    stage, observer = law_sections(spec)["stage"], law_sections(spec)["observer"]
    assert (stage["m"], stage["b"], stage["k"]) == (2.17 * 2.0, 1078.0 * 0.5, 3e5 * 4.0)
    assert (stage["mass_factor"], stage["damping_factor"], stage["stiffness_factor"]) == (2.0, 0.5, 4.0)
    assert (observer["m"], observer["b"], observer["k"]) == (stage["m"], stage["b"], stage["k"])
    # the default spec's laws are built on its own stage, and design.json says nothing more
    assert law_sections(default_spec)["stage"] == {"m": 2.17, "b": 1078.0, "k": 3e5}


def test_the_search_margins_are_the_certifiers(default_spec, search_corners):
    """The search's vectorised alphas against design/certify.py's per-corner analysis (its peak refined
    between grid points, its own eigenvalue test) on every 37th corner, for two laws."""
    certified = load_spec("certified")
    for spec in (default_spec, certified):
        _, controller = candidate(spec, tuned_values(spec))
        fast = search_corners.alphas(controller, 1e-4)
        loops = certify.LawLoops(controller, 1e-4, search_corners.omega)
        for i in range(0, len(search_corners.plants), 37):
            exact = loops.analyse(search_corners.plants[i])["alpha"]
            assert fast[i] == pytest.approx(exact, abs=0.005), search_corners.plants[i].name


def test_the_certified_spec_holds_where_the_default_gains_do_not(default_spec, search_corners):
    certified = load_spec("certified")
    alphas = {}
    for name, spec in (("default", default_spec), ("certified", certified)):
        _, controller = candidate(spec, tuned_values(spec))
        alphas[name] = search_corners.alphas(controller, 1e-4)
    assert np.min(alphas["certified"]) >= certified.uncertainty.min_disk_margin
    assert np.sum(alphas["default"] < 0.67) > len(search_corners.plants) // 2
    # both grids span the same corners but the band's: 7 mode frequencies here (no mode, 1500 .. 4000 Hz)
    assert len(search_corners.plants) == len(corners(default_spec.stage, default_spec.uncertainty)) // 27 * 7


def test_robustness_costs_low_frequency_sensitivity(default_spec):
    """What the certified set pays: its nominal loop rejects a low-frequency input disturbance less."""
    _, default_law = candidate(default_spec, tuned_values(default_spec))
    certified = load_spec("certified")
    _, certified_law = candidate(certified, tuned_values(certified))
    assert low_frequency_sensitivity(certified_law, certified) > 3 * low_frequency_sensitivity(default_law, default_spec)


def test_tune_certified_refuses_when_its_budget_finds_nothing(capsys):
    assert design_main(["tune-certified", "default", "--evaluations", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("python -m design tune-certified: error: default: no smc gains within ")
    assert "holds the disk margin at every corner (best alpha 0.000, need 0.67)" in err


@pytest.mark.parametrize("law,steps", [("smc", 200_000), ("pid", 50_000)])
def test_the_certified_design_is_bit_exact(tmp_path, law, steps):
    """Its model factors and gains move every coefficient and so the formats: the firmware
    generated from it against the bit-true model on random and extreme inputs."""
    spec = load_spec("certified").replace(fixed_point={"simulation_s": 0.0})
    design = design_from_spec(spec, identify_plant_record(spec))
    assert design.stage.stiffness_factor == spec.tuned.model_stiffness_factor
    generate(design, tmp_path)
    compile_library([tmp_path / "pzc_controller.c", tmp_path / "pzc_controller_f64.c"], tmp_path / "libpzc.so")
    records = random_extreme_records(design, steps, seed=25)
    codes = assert_bit_exact(build_runner(tmp_path), law, records, design.fixed_point, tmp_path)
    assert codes.min() >= design.fixed_point.constants.code_min
