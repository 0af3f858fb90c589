"""The typed design (design/typed.py): exact round trips, seeded faults named by field path,
attribute access, immutability, and the file loader."""
import copy
import dataclasses
import json
import math
import pickle

import pytest

from design.errors import DesignError
from design.pipeline import SCHEMA, design_json, write_design
from design.typed import (
    OBSERVER_PATTERNS,
    Constants,
    Design,
    Dot,
    FixedPoint,
    FrozenDict,
    Observer,
    Smc,
    Stage,
    Term,
    load_design,
)
from design.typed import SCHEMA as TYPED_SCHEMA


def dumps(design: dict) -> str:
    return design_json(design) + "\n"  # as write_design writes it


@pytest.fixture
def design_dict(default_design):
    """design.json's content of the default design (a fresh copy): what the file holds."""
    return default_design.to_dict()


@pytest.fixture(scope="module")
def variant_designs(default_spec, plant_model):
    """design.json's content of designs of other shapes: no simulated ranges, one play operator,
    24-bit words."""
    from sim.loop.plant_design import design_from_spec

    return {
        "no_simulation": design_from_spec(default_spec.replace(fixed_point={"simulation_s": 0.0}), plant_model).to_dict(),
        "one_play": design_from_spec(default_spec.replace(hysteresis_model={"orders": "fixed", "play_operators": 1})).to_dict(),
        "24_bit_words": design_from_spec(default_spec.replace(fixed_point={"word_bits": 24, "simulation_s": 0.0}),
                                         plant_model).to_dict(),
    }


# -- round trips ---------------------------------------------------------------------------

def test_default_design_round_trips_exactly(design_dict):
    before = copy.deepcopy(design_dict)
    out = Design.from_dict(design_dict).to_dict()
    assert out == design_dict
    assert dumps(out) == dumps(design_dict)  # same keys, same order, same number types
    assert design_dict == before  # the input is not changed


@pytest.mark.parametrize("name", ["no_simulation", "one_play", "24_bit_words"])
def test_variant_designs_round_trip_exactly(variant_designs, name):
    design = variant_designs[name]
    typed = Design.from_dict(design)
    assert typed.to_dict() == design and dumps(typed.to_dict()) == dumps(design)
    fp = typed.fixed_point
    if name == "no_simulation":
        assert fp.simulated_max is None and fp.worst_case_vs_simulated is None and "simulated_max" not in typed.to_dict()["fixed_point"]
    if name == "one_play":
        assert len(fp.constants.play_r) == len(fp.constants_real.play_r) == 1
    if name == "24_bit_words":
        assert (fp.word_bits, fp.word_min, fp.word_max) == (24, -(2**23), 2**23 - 1)


def test_file_round_trip_is_byte_identical(default_design, tmp_path):
    path = write_design(default_design, tmp_path / "design.json")
    typed = load_design(path)
    assert dumps(typed.to_dict()) == path.read_text()
    assert Design.from_json_file(path) == typed == default_design


def test_a_float_only_design_needs_the_flag(design_dict):
    float_only = {k: v for k, v in design_dict.items() if k != "fixed_point"}
    with pytest.raises(DesignError, match=r"^design.json: fixed_point: missing field$"):
        Design.from_dict(float_only)
    typed = Design.from_dict(float_only, fixed_point_required=False)
    assert typed.fixed_point is None and typed.to_dict() == float_only


def test_an_old_design_without_deadzone_side(design_dict):
    old = copy.deepcopy(design_dict)
    del old["fixed_point"]["deadzone_side"]
    typed = Design.from_dict(old)
    assert typed.fixed_point.deadzone_side is None and typed.to_dict() == old


def test_ints_stay_ints_and_an_int_is_a_fine_float(design_dict):
    bad = copy.deepcopy(design_dict)
    bad["stage"]["m"] = 2
    typed = Design.from_dict(bad)
    assert typed.stage.m == 2 and type(typed.to_dict()["stage"]["m"]) is int
    dac = Design.from_dict(design_dict).fixed_point.dots["dac"]
    assert type(dac.bias) is int and dac.clamp == tuple(design_dict["fixed_point"]["dots"]["dac"]["clamp"])


# -- seeded faults: each names the exact field path ------------------------------------------

def seeded(design: dict, path: tuple, value):
    """A copy of design with the field at path replaced by value (or deleted: value is KeyError)."""
    bad = copy.deepcopy(design)
    node = bad
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    elif callable(value):
        node[path[-1]] = value(node[path[-1]])
    else:
        node[path[-1]] = value
    return bad


FAULTS = [
    # (what, path in the dict, new value, field path in the message, what the message says)
    ("missing top-level field", ("sample_time_s",), KeyError, "sample_time_s", "missing field"),
    ("missing section field", ("stage", "k"), KeyError, "stage.k", "missing field"),
    ("missing converter field", ("converters", "position_adc", "bits"), KeyError, "converters.position_adc.bits",
     "missing field"),
    ("missing term shift", ("fixed_point", "dots", "law", "terms", 0, "shift"), KeyError,
     "fixed_point.dots.law.terms[0].shift", "missing field"),
    ("missing open-ended section", ("observer", "report"), KeyError, "observer.report", "missing field"),
    ("string for a number", ("smc", "lambda"), "x", "smc.lambda", "expected a finite number, got 'x'"),
    ("bool for a number", ("stage", "m"), True, "stage.m", "expected a finite number, got True"),
    ("bool for an integer", ("converters", "dac", "bits"), True, "converters.dac.bits", "expected an integer, got True"),
    ("float for an integer", ("fixed_point", "word_bits"), 32.0, "fixed_point.word_bits", "expected an integer, got 32.0"),
    ("NaN", ("observer", "L", 1), math.nan, "observer.L[1]", "expected a finite number, got nan"),
    ("infinity", ("fixed_point", "dots", "sliding", "terms", 2, "value"), math.inf,
     "fixed_point.dots.sliding.terms[2].value", "expected a finite number, got inf"),
    ("negative mass", ("stage", "m"), -2.17, "stage.m", "expected a number > 0 (kg), got -2.17"),
    ("zero sample time", ("sample_time_s",), 0.0, "sample_time_s", "expected a number > 0 (s), got 0.0"),
    ("converter bits out of range", ("converters", "force_adc", "bits"), 40, "converters.force_adc.bits",
     "expected an integer in 1..32 (bit), got 40"),
    ("word_bits out of range", ("fixed_point", "word_bits"), 7, "fixed_point.word_bits",
     "expected an integer in 8..32 (bit), got 7"),
    ("wrong-length L", ("observer", "L"), lambda L: L[:2], "observer.L", "expected a list of 3 numbers, got 2 entries"),
    ("short matrix row", ("observer", "Ad", 2), lambda row: row[:2], "observer.Ad[2]",
     "expected a list of 3 numbers, got 2 entries"),
    ("unknown field", ("smc", "lamda"), 0.3, "smc.lamda", "unknown field"),
    ("unknown top-level field", ("comment",), "hi", "comment", "unknown field"),
    ("unknown field in a dot", ("fixed_point", "dots", "ratio", "saturate"), True, "fixed_point.dots.ratio.saturate",
     "unknown field"),
    ("inverted clamp", ("fixed_point", "dots", "sliding", "clamp"), lambda c: [c[1], c[0]],
     "fixed_point.dots.sliding.clamp", "expected [lo, hi] with lo <= hi"),
    ("clamp without its real value", ("fixed_point", "dots", "ratio", "clamp_value"), KeyError,
     "fixed_point.dots.ratio.clamp_value", "missing field"),
    ("shift out of range", ("fixed_point", "dots", "law", "terms", 0, "shift"), 70,
     "fixed_point.dots.law.terms[0].shift", "expected an integer in -62..62 (bit), got 70"),
    ("coefficient outside the normal form", ("fixed_point", "dots", "law", "terms", 0, "coef"), 2**62,
     "fixed_point.dots.law.terms[0].coef", "expected an integer in -2^62..2^62 - 1"),
    ("term of an unknown signal", ("fixed_point", "dots", "law", "terms", 1, "signal"), "nowhere",
     "fixed_point.dots.law.terms[1].signal", "signal 'nowhere' has no class"),
    ("wrong dead-zone side", ("fixed_point", "deadzone_side", 0), 2, "fixed_point.deadzone_side[0]",
     "expected an integer in -1..1"),
    ("constants shorter than the plays", ("fixed_point", "constants", "play_r"), lambda r: r[:-1],
     "fixed_point.constants.play_r", "expected a list of 10 entries (one per play operator"),
    ("word_min inconsistent", ("fixed_point", "word_min"), -(2**30), "fixed_point.word_min",
     "expected -2147483648 for word_bits = 32"),
    ("report not an object", ("fixed_point", "quantisation"), [1, 2], "fixed_point.quantisation",
     "expected an object, got [1, 2]"),
    ("wrong schema", ("schema",), "piezo-fw/design/0", "schema", "expected 'piezo-fw/design/1'"),
    ("inverted converter range", ("converters", "dac", "max"), -20.0, "converters.dac.max",
     "expected a number above converters.dac.min = -10.0, got -20.0"),
    ("non-invertible PI model", ("pi_model", "play", "w", 0), -0.5, "pi_model", "not invertible"),
    ("unknown gain set", ("smc", "gain_set"), "paper", "smc.gain_set", "expected one of 'table1', 'tuned', 'stage'"),
]


@pytest.mark.parametrize("what,path,value,field,message", FAULTS, ids=[f[0] for f in FAULTS])
def test_seeded_fault_names_the_field(design_dict, what, path, value, field, message):
    with pytest.raises(DesignError) as err:
        Design.from_dict(seeded(design_dict, path, value))
    text = str(err.value)
    assert text.startswith(f"design.json: {field}: "), text
    assert message in text, text


def test_the_message_is_exactly_the_documented_one(design_dict):
    with pytest.raises(DesignError) as err:
        Design.from_dict(seeded(design_dict, ("smc", "lambda"), "x"))
    assert str(err.value) == "design.json: smc.lambda: expected a finite number, got 'x'"


def test_a_section_on_its_own_names_its_own_path(design_dict):
    with pytest.raises(DesignError, match=r"^smc\.gamma: missing field$"):
        Smc.from_dict({k: v for k, v in design_dict["smc"].items() if k != "gamma"})
    with pytest.raises(DesignError, match=r"^fixed_point\.dots\.law\.terms\[3\]\.coef: expected an integer, got 1\.5$"):
        FixedPoint.from_dict(seeded(design_dict, ("fixed_point", "dots", "law", "terms", 3, "coef"), 1.5)["fixed_point"])
    with pytest.raises(DesignError, match=r"^stage: expected an object, got \[1, 2\]$"):
        Stage.from_dict([1, 2])


# -- the file loader -------------------------------------------------------------------------

def test_load_design_errors_name_the_file(design_dict, tmp_path):
    with pytest.raises(DesignError, match="no such design file"):
        load_design(tmp_path / "absent.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(DesignError, match="bad.json: not valid JSON"):
        load_design(tmp_path / "bad.json")
    (tmp_path / "old.json").write_text(json.dumps({**design_dict, "schema": "piezo-fw/design/0"}))
    with pytest.raises(DesignError, match=r"old.json: schema is 'piezo-fw/design/0', expected 'piezo-fw/design/1'"):
        load_design(tmp_path / "old.json")
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(seeded(design_dict, ("pid", "kp"), math.nan)))  # json writes NaN
    with pytest.raises(DesignError) as err:
        load_design(path)
    assert str(err.value) == f"{path}: pid.kp: expected a finite number, got nan"


def test_schema_strings_agree():
    from design.observer import PATTERNS

    assert TYPED_SCHEMA == SCHEMA == "piezo-fw/design/1"
    assert OBSERVER_PATTERNS == PATTERNS


# -- attribute access and immutability ------------------------------------------------------

def test_attribute_access(design_dict):
    typed = Design.from_dict(design_dict)
    assert typed.smc.lambda_ == design_dict["smc"]["lambda"]  # the JSON key stays "lambda"
    assert "lambda" in typed.smc.to_dict() and "lambda_" not in typed.smc.to_dict()
    assert not hasattr(typed.smc, "lambda")
    assert typed.stage.k == design_dict["stage"]["k"]
    assert typed.converters.position_adc.bits == 16
    assert typed.observer.L == tuple(design_dict["observer"]["L"]) and len(typed.observer.Ad) == 3
    fp = typed.fixed_point
    law = fp.dots["law"]
    assert isinstance(law, Dot) and isinstance(law.terms[0], Term)
    assert law.terms[0].shift == design_dict["fixed_point"]["dots"]["law"]["terms"][0]["shift"]
    assert fp.dots["sliding"].clamp[0] < fp.dots["sliding"].clamp[1] and law.clamp is None
    assert fp.formats[fp.signal_class[law.out]] == law.out_frac_bits
    assert isinstance(fp.constants, Constants) and fp.constants.code_max == 65535
    assert isinstance(typed.observer, Observer) and typed.observer.report["form"] == "current"


def test_frozen(design_dict):
    typed = Design.from_dict(design_dict)
    with pytest.raises(dataclasses.FrozenInstanceError):
        typed.smc.lambda_ = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        typed.fixed_point = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        typed.fixed_point.dots["law"].terms[0].coef = 0
    with pytest.raises(TypeError):
        typed.fixed_point.formats["position"] = 0  # FrozenDict: read-only
    assert isinstance(typed.fixed_point.formats, FrozenDict) and isinstance(typed.observer.Ad, tuple)
    # it owns its data: changing the input or the output afterwards changes nothing
    source = copy.deepcopy(design_dict)
    typed = Design.from_dict(source)
    source["pi_model"]["play_offset"] = 0.0
    source["smc"]["lambda"] = 0.0
    typed.to_dict()["observer"]["report"]["form"] = "changed"
    assert typed.to_dict() == design_dict
    assert pickle.loads(pickle.dumps(typed)) == typed
    assert dataclasses.replace(typed.smc, gamma=2.0).gamma == 2.0 and typed.smc.gamma != 2.0


# -- one form in code: the dict only at the file boundary -------------------------------------

def test_read_design_gives_the_consumers_the_typed_design(default_design, tmp_path):
    """read_design returns the typed Design, the form every consumer reads; build_design
    returns it too. A dict handed to a consumer is refused by name, not half-read."""
    from codegen.generate import render
    from design.laws import SmcFloat
    from design.pipeline import read_design
    from sim.verification.bittrue import BitTrueSmc

    assert isinstance(default_design, Design)  # build_design's result (the session fixture)
    typed = read_design(write_design(default_design, tmp_path / "design.json"))
    assert isinstance(typed, Design) and not isinstance(typed, dict)
    assert typed == default_design and isinstance(typed.fixed_point, FixedPoint)
    as_dict = typed.to_dict()
    for consumer in (lambda d: render(d, "fixed"), SmcFloat, BitTrueSmc):
        with pytest.raises(TypeError, match=r"expected .*typed.*got dict"):
            consumer(as_dict)
    assert render(typed, "fixed") == render(default_design, "fixed")


@pytest.mark.parametrize("name", ["default", "no_simulation", "one_play", "24_bit_words"])
def test_design_json_round_trips_byte_identical(default_design, variant_designs, name, tmp_path):
    """write -> read -> write gives the same bytes, read gives the same typed design."""
    from design.pipeline import read_design

    design = default_design if name == "default" else Design.from_dict(variant_designs[name])
    first = write_design(design, tmp_path / "first.json")
    again = read_design(first)
    second = write_design(again, tmp_path / "second.json")
    assert again == design
    assert first.read_bytes() == second.read_bytes()
    assert first.read_text() == dumps(design.to_dict())
