"""Monte Carlo campaign files (TOML): a base scenario, draws, a seed, and a distribution per varied key.

    base = "table2"              # a scenario name (sim/plant/scenarios/) or a path relative to this file
    draws = 256                  # number of draws (python -m sim campaign --draws overrides it)
    seed = 14                    # integer >= 0: with a draw's index, all that its values depend on
    divergence_limit_um = 10.0   # optional, default 10: a run with |x - xd| above it (after the
                                 # metrics' settling time) or any non-finite signal has diverged

    [vary."stage.mass_kg"]       # a scenario key, section.name, in quotes
    distribution = "uniform"     # uniform | log_uniform | clipped_normal | choice
    low = 0.7                    # uniform, log_uniform (0 < low), clipped_normal: the range
    high = 1.3
    relative = true              # optional: the value is the base scenario's value times the draw

`clipped_normal` takes `mean`, `sd`, `low`, `high` (a normal draw set to the nearer bound when
outside [low, high]); `choice` takes `values = [...]`, any values of the key (lists for a list
key: `temperature.values_C` among profiles). On an integer key, `uniform` draws an integer in
[low, high] inclusive; `log_uniform` and `clipped_normal` need a float key, `relative` a number.

The file is read as strictly as a scenario: an unknown key, a wrong type, an empty range, or a
distribution whose support leaves the key's physical limits (the scenario schema's checks and
its consistency checks, at each end of the range or at each choice) stops with one
`CampaignError` naming the file and the key.

Draw `index` is reproducible from (seed, index) alone: its values come from
`numpy.random.SeedSequence(seed).spawn(...)[index]` (`SeedSequence(seed, spawn_key=(index,))`),
and each varied key from that draw's child named by the CRC-32 of the key, so adding or removing a
varied key leaves every other key's value in every draw unchanged.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from design.errors import CampaignError, ScenarioError
from design.toml_schema import check_value, sections_toml
from sim.plant.scenario import SECTIONS, Scenario, load_scenario

CAMPAIGN_DIR = Path(__file__).resolve().parents[1] / "campaigns"
DISTRIBUTIONS = {  # distribution -> the keys it needs (besides `distribution` and the optional `relative`)
    "uniform": ("low", "high"),
    "log_uniform": ("low", "high"),
    "clipped_normal": ("mean", "sd", "low", "high"),
    "choice": ("values",),
}
TOP_KEYS = ("base", "draws", "seed", "divergence_limit_um", "vary")
DEFAULT_DIVERGENCE_LIMIT_UM = 10.0


@dataclass(frozen=True)
class Vary:
    """One varied scenario key and its distribution (numbers as in the file; `relative` scales `base_value`)."""

    key: str
    distribution: str
    low: float | int | None = None
    high: float | int | None = None
    mean: float | None = None
    sd: float | None = None
    values: tuple | None = None
    relative: bool = False
    base_value: object = None

    @property
    def section(self) -> str:
        """The scenario section ("stage" of "stage.mass_kg")."""
        return self.key.split(".", 1)[0]

    @property
    def name(self) -> str:
        """The key inside its section ("mass_kg")."""
        return self.key.split(".", 1)[1]

    def draw(self, rng: np.random.Generator):
        """One value of the key, before `relative` scaling and the scenario's checks.

        Parameters
        ----------
        rng : numpy.random.Generator
            The key's own generator for this draw.

        Returns
        -------
        object
            A float, an int (integer key), or one of `values`.
        """
        if self.distribution == "choice":
            return self.values[int(rng.integers(len(self.values)))]
        if self.distribution == "uniform":
            if isinstance(self.base_value, int) and not isinstance(self.base_value, bool):
                return int(rng.integers(self.low, self.high, endpoint=True))
            return float(self.low + (self.high - self.low) * rng.random())
        if self.distribution == "log_uniform":
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        return float(min(max(rng.normal(self.mean, self.sd), self.low), self.high))

    def describe(self) -> str:
        """One line: the distribution and its numbers ("uniform 0.7 .. 1.3 x base 2.17")."""
        if self.distribution == "choice":
            text = f"choice of {[list(v) if isinstance(v, tuple) else v for v in self.values]}"
        elif self.distribution == "clipped_normal":
            text = f"clipped_normal mean {self.mean} sd {self.sd} in {self.low} .. {self.high}"
        else:
            text = f"{self.distribution} {self.low} .. {self.high}"
        return text + (f" x base {self.base_value!r}" if self.relative else "")


@dataclass(frozen=True)
class Campaign:
    """A loaded campaign file: the base scenario, the number of draws, the seed and the varied keys."""

    path: Path
    base_name: str
    base: Scenario
    draws: int
    seed: int
    divergence_limit_um: float
    vary: dict

    @property
    def fingerprint(self) -> str:
        """sha256 of what the draws and the divergence flag depend on (base, seed, distributions, limit)."""
        content = {"base": dataclasses.asdict(self.base), "seed": self.seed,
                   "divergence_limit_um": self.divergence_limit_um,
                   "vary": {k: dataclasses.asdict(v) for k, v in self.vary.items()}}
        return hashlib.sha256(json.dumps(content, sort_keys=True, default=list).encode()).hexdigest()


def campaign_path(path: str | Path) -> Path:
    """A campaign file's path: a bare name ("robustness") is looked up in sim/campaigns/.

    Parameters
    ----------
    path : str or Path
        A TOML file, or a name in sim/campaigns/.

    Returns
    -------
    Path
        The file (it may not exist; `load_campaign` says so).
    """
    path = Path(path)
    if not path.exists() and not path.suffix and (CAMPAIGN_DIR / f"{path}.toml").exists():
        return CAMPAIGN_DIR / f"{path}.toml"
    return path


def load_campaign(path: str | Path) -> Campaign:
    """Read and check a campaign file.

    Parameters
    ----------
    path : str or Path
        Campaign TOML file, or a bare name in sim/campaigns/ ("robustness").

    Returns
    -------
    Campaign
        The campaign; `CampaignError` names the file and the key of anything wrong.
    """
    path = campaign_path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CampaignError(f"{path}: no such campaign file") from None
    except tomllib.TOMLDecodeError as err:
        raise CampaignError(f"{path}: not valid TOML: {err}") from None
    for key in data:
        if key not in TOP_KEYS:
            raise CampaignError(f"{path}: unknown key '{key}' (known: {', '.join(TOP_KEYS)})")
    for key in ("base", "draws", "seed", "vary"):
        if key not in data:
            raise CampaignError(f"{path}: missing key '{key}'")
    base_name = data["base"]
    if not isinstance(base_name, str):
        raise CampaignError(f"{path}: 'base' must be a scenario name or path (a string), got {base_name!r}")
    draws = _integer(path, "draws", data["draws"], 1)
    seed = _integer(path, "seed", data["seed"], 0)
    limit = data.get("divergence_limit_um", DEFAULT_DIVERGENCE_LIMIT_UM)
    if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not math.isfinite(limit) or limit <= 0:
        raise CampaignError(f"{path}: 'divergence_limit_um' [um] must be a number > 0, got {limit!r}")
    base = _base_scenario(path, base_name)
    tables = data["vary"]
    if not isinstance(tables, dict) or not tables:
        raise CampaignError(f"{path}: 'vary' must hold at least one table [vary.\"section.key\"]")
    vary = {key: parse_vary(path, key, table, base) for key, table in tables.items()}
    return Campaign(path, base_name, base, draws, seed, float(limit), vary)


def parse_distribution(path, key: str, table) -> Vary:
    """Check a [vary."key"] table on its own: its keys, types and ranges, not yet the scenario's limits.

    Parameters
    ----------
    path : str or Path
        The campaign file, for messages.
    key : str
        The varied key ("stage.mass_kg").
    table : object
        The table as TOML gives it.

    Returns
    -------
    Vary
        The distribution, `base_value` not set.
    """
    where = f"{path}: 'vary.\"{key}\""
    if not isinstance(table, dict):
        raise CampaignError(f"{where}' must be a table [vary.\"{key}\"], got {table!r}")
    if "distribution" not in table:
        raise CampaignError(f"{where}.distribution' is missing: one of {', '.join(DISTRIBUTIONS)}")
    kind = table["distribution"]
    if kind not in DISTRIBUTIONS:
        raise CampaignError(f"{where}.distribution' must be one of {', '.join(DISTRIBUTIONS)}, got {kind!r}")
    needed = DISTRIBUTIONS[kind]
    for name in table:
        if name not in (*needed, "distribution", "relative"):
            raise CampaignError(f"{where}.{name}': unknown key for a {kind} distribution "
                                f"(known: distribution, {', '.join(needed)}, relative)")
    for name in needed:
        if name not in table:
            raise CampaignError(f"{where}.{name}' is missing (a {kind} distribution needs {', '.join(needed)})")
    relative = table.get("relative", False)
    if not isinstance(relative, bool):
        raise CampaignError(f"{where}.relative' must be true or false, got {relative!r}")
    if kind == "choice":
        values = table["values"]
        if not isinstance(values, list):
            raise CampaignError(f"{where}.values' must be a list, got {values!r}")
        if not values:
            raise CampaignError(f"{where}.values': empty range (values = [] leaves nothing to choose)")
        return Vary(key, kind, values=tuple(tuple(v) if isinstance(v, list) else v for v in values), relative=relative)
    numbers = {}
    for name in needed:
        value = table[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise CampaignError(f"{where}.{name}' must be a finite number, got {value!r}")
        numbers[name] = value
    low, high = numbers["low"], numbers["high"]
    if not low < high:
        raise CampaignError(f"{where}': empty range (low = {low!r} is not below high = {high!r})")
    if kind == "log_uniform" and low <= 0:
        raise CampaignError(f"{where}.low' must be > 0 for a log_uniform distribution, got {low!r}")
    if kind == "clipped_normal":
        if numbers["sd"] <= 0:
            raise CampaignError(f"{where}.sd' must be > 0, got {numbers['sd']!r}")
        if not low <= numbers["mean"] <= high:
            raise CampaignError(f"{where}.mean' must lie in low .. high ({low!r} .. {high!r}), got {numbers['mean']!r}")
    return Vary(key, kind, relative=relative, **numbers)


def parse_vary(path, key: str, table, base: Scenario) -> Vary:
    """Check a [vary."key"] table against the scenario: the key exists, and the support is physical.

    Parameters
    ----------
    path : str or Path
        The campaign file, for messages.
    key : str
        The varied scenario key, "section.name".
    table : object
        The table as TOML gives it.
    base : Scenario
        The base scenario (relative ranges scale its value; the consistency checks run on it).

    Returns
    -------
    Vary
        The checked distribution, with the base scenario's value.
    """
    where = f"{path}: 'vary.\"{key}\"'"
    section, _, name = key.partition(".")
    if not name:
        inner = next(iter(table), "name") if isinstance(table, dict) else "name"
        raise CampaignError(f"{where}: a varied key is a scenario key section.name, in quotes: "
                            f"[vary.\"{key}.{inner}\"]")
    if section not in SECTIONS:
        raise CampaignError(f"{where}: unknown scenario section '{section}' (known: {', '.join(SECTIONS)})")
    fields = {f.name: f for f in dataclasses.fields(SECTIONS[section])}
    if name not in fields:
        raise CampaignError(f"{where}: unknown scenario key (known in [{section}]: {', '.join(fields)})")
    vary = dataclasses.replace(parse_distribution(path, key, table), base_value=getattr(getattr(base, section), name))
    kind, base_value = vary.distribution, vary.base_value
    integer = isinstance(base_value, int) and not isinstance(base_value, bool)
    if vary.relative and not isinstance(base_value, float):
        raise CampaignError(f"{where}: relative = true needs a float key; '{key}' holds {base_value!r}")
    if integer and kind in ("log_uniform", "clipped_normal"):
        raise CampaignError(f"{where}: {kind} needs a float key; '{key}' is an integer (use uniform or choice)")
    if kind != "choice" and (isinstance(base_value, bool) or not isinstance(base_value, (int, float))):
        raise CampaignError(f"{where}: {kind} needs a number key; '{key}' holds {base_value!r} (use choice)")
    if integer and kind == "uniform" and not all(isinstance(v, int) for v in (vary.low, vary.high)):
        raise CampaignError(f"{where}: '{key}' is an integer key: low and high must be integers, got {vary.low!r} .. {vary.high!r}")
    ends = vary.values if kind == "choice" else (vary.low, vary.high)
    for end in ends:
        _physical(where, vary, end, base)
    return vary


def draw_values(campaign: Campaign, index: int) -> dict:
    """The varied keys' values of one draw (after `relative` scaling), from (seed, index) alone.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    index : int
        The draw, >= 0.

    Returns
    -------
    dict of str to object
        Scenario key -> value, in the units of the scenario schema (docs/scenario-schema.md).
    """
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0:
        raise CampaignError(f"{campaign.path}: draw index must be an integer >= 0, got {index!r}")
    values = {}
    for key, vary in campaign.vary.items():
        rng = np.random.default_rng(key_seed(campaign.seed, int(index), key))
        value = vary.draw(rng)
        if vary.relative:
            value = vary.base_value * value
        section_cls = SECTIONS[vary.section]
        values[key] = check_value(section_cls, vary.name, list(value) if isinstance(value, tuple) else value,
                                  CampaignError, campaign.path, f"vary.\"{key}\" (draw {index})")
    return values


def key_seed(seed: int, index: int, key: str) -> np.random.SeedSequence:
    """The seed of one key in one draw: child `index` of SeedSequence(seed), then its child crc32(key).

    Parameters
    ----------
    seed : int
        The campaign's seed.
    index : int
        The draw.
    key : str
        The varied scenario key.

    Returns
    -------
    numpy.random.SeedSequence
        `SeedSequence(seed, spawn_key=(index, crc32(key)))`: the same as spawning child `index`
        of SeedSequence(seed), then that child's child crc32(key).
    """
    return np.random.SeedSequence(seed, spawn_key=(index, zlib.crc32(key.encode())))


def draw_scenario(campaign: Campaign, index: int, duration_s: float | None = None) -> Scenario:
    """Draw `index` as a complete scenario: the base with the drawn values (and run length, if given).

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    index : int
        The draw, >= 0.
    duration_s : float, optional
        Run length (s) replacing the base scenario's `run.duration_s`.

    Returns
    -------
    Scenario
        The scenario; `run.name` is the base's name with "-draw<index>".
    """
    sections: dict[str, dict] = {"run": {"name": f"{campaign.base.run.name}-draw{index:05d}",
                                         "description": f"Draw {index} of campaign {campaign.path.name} "
                                                        f"(seed {campaign.seed}) on {campaign.base.run.name}"}}
    if duration_s is not None:
        sections["run"]["duration_s"] = float(duration_s)
    for key, value in draw_values(campaign, index).items():
        section, _, name = key.partition(".")
        sections.setdefault(section, {})[name] = value
    try:
        return campaign.base.replace(**sections)
    except ScenarioError as err:
        raise CampaignError(f"{campaign.path}: draw {index} is not a valid scenario: "
                            f"{str(err).removeprefix('<replace>: ')}") from None


def draw_toml(campaign: Campaign, index: int, scenario: Scenario) -> str:
    """A draw's scenario as a TOML file that states every key (`load_scenario` gives it back equal).

    Parameters
    ----------
    campaign : Campaign
        The campaign it was drawn from.
    index : int
        The draw.
    scenario : Scenario
        `draw_scenario(campaign, index, ...)`.

    Returns
    -------
    str
        The file's text, the drawn values listed in its header.
    """
    values = draw_values(campaign, index)
    header = [(f"Draw {index} of the Monte Carlo campaign {campaign.path.name} (seed {campaign.seed}, "
               f"base {campaign.base_name}), written by python -m sim campaign."),
              "Every key is stated; the drawn ones:"]
    header += [f"  {key} = {list(v) if isinstance(v, tuple) else v!r}  ({campaign.vary[key].describe()})"
               for key, v in values.items()]
    return sections_toml(scenario, "\n".join(header))


def write_draw(campaign: Campaign, index: int, scenario: Scenario, path: str | Path) -> Path:
    """Write a draw's scenario file and check that it loads back to the same scenario.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    index : int
        The draw.
    scenario : Scenario
        The draw's scenario.
    path : str or Path
        The file to write.

    Returns
    -------
    Path
        The file.
    """
    path = Path(path)
    text = draw_toml(campaign, index, scenario)
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)
    if load_scenario(path) != scenario:
        raise CampaignError(f"{path}: the written scenario of draw {index} does not load back to the drawn one")
    return path


def _integer(path, key, value, minimum):
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise CampaignError(f"{path}: '{key}' must be an integer >= {minimum}, got {value!r}")
    return value


def _base_scenario(path: Path, name: str) -> Scenario:
    candidate = (path.parent / name) if (path.parent / name).is_file() else Path(name)
    try:
        return load_scenario(candidate)
    except ScenarioError as err:
        raise CampaignError(f"{path}: 'base' = {name!r}: {err}") from None


def _physical(where: str, vary: Vary, end, base: Scenario) -> None:
    """Refuse an end of the support (or a choice) that the scenario's checks refuse."""
    value = list(end) if isinstance(end, tuple) else end
    shown = f"{value!r} x base {vary.base_value!r}" if vary.relative else f"{value!r}"
    if vary.relative:
        value = vary.base_value * end
    try:
        checked = check_value(SECTIONS[vary.section], vary.name, value, CampaignError, "", vary.key)
        base.replace(**{vary.section: {vary.name: checked}})
    except (CampaignError, ScenarioError) as err:
        reason = str(err).removeprefix("<replace>: ").removeprefix(": ")
        raise CampaignError(f"{where}: {vary.distribution} reaches {shown}, outside the scenario's limits: {reason}") from None
