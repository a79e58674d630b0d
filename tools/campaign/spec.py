"""Campaign specs: the YAML file, its validation, and the scenarios it plans (DESIGN §10).

A spec::

    name: mismatch
    duration: 60            # simulated time per scenario [s]
    seed: 0                 # root seed; every scenario's seed derives from it
    seeds: 1                # repetitions of each scenario with different seeds
    plant: mujoco           # or analytic
    config: FILE.yaml       # optional config file the base applies to (default TABLE II)
    base: {}                # dotted overrides on that config
    samples: 200            # Latin-hypercube draws of the sampled factors
    factors:
      model.params.J: {relative: 0.2}             # uniform within ±20 % of the base value
      model.params.r: {uniform: [0.009, 0.011]}
      sensor.bias: {normal: [0.0, 0.01]}          # mean, standard deviation
      sensor.noise: {loguniform: [0.002, 0.05]}
      detector.median: {values: [true, false]}    # a grid factor, crossed with every draw

The scenarios are every draw x every grid point x every seed. Any config key may be a factor;
every scenario's config is built (and so checked, with the config's one-line messages) when the
campaign is planned, before anything runs.

Seeds: ``numpy.random.SeedSequence(seed).spawn(1 + seeds)``; child 0 drives the Latin hypercube,
child ``1 + k`` gives the ``run.seed`` of repetition ``k`` of *every* draw and grid point (common
random numbers: two scenarios of one repetition differ by their factors only, not by their noise).

A scenario's id hashes its canonical form: the complete config it runs (every key, ``run.seed``
included, so spelling does not matter), the duration, the plant and :func:`code_version`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import platform
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import import_module, resources
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from yoyo.config import Config, ConfigError, load_config

__all__ = ["SpecError", "Factor", "CampaignSpec", "Scenario", "load_spec", "shipped_specs",
           "base_config", "flatten", "scenario_config", "code_version", "code_files", "code_digest", "plan",
           "SAMPLED", "GRID"]

#: Sampled factor kinds (drawn by the Latin hypercube) and the grid kind.
SAMPLED = ("relative", "uniform", "normal", "loguniform")
GRID = "values"
_KEYS = ("name", "description", "duration", "seed", "seeds", "plant", "config", "base", "samples",
         "factors")
_PLANTS = ("mujoco", "analytic")


class SpecError(ConfigError):
    """A campaign spec is unreadable or invalid (one-line message naming the file and key)."""


@dataclass(frozen=True)
class Factor:
    """One factor: a dotted config key and how its values are chosen.

    ``kind`` is one of :data:`SAMPLED` or ``"values"``; ``args`` is the relative half-width
    (``relative``), ``(low, high)`` (``uniform``, ``loguniform``), ``(mean, std)`` (``normal``)
    or the tuple of grid values (``values``), in the key's own units.
    """

    key: str
    kind: str
    args: tuple

    @property
    def sampled(self) -> bool:
        return self.kind != GRID

    def to_json(self) -> dict:
        return {"key": self.key, "kind": self.kind, "args": list(self.args)}


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see the module docstring for the YAML)."""

    name: str
    source: str
    duration: float
    seed: int = 0
    seeds: int = 1
    plant: str = "mujoco"
    config: str | None = None
    base: dict = field(default_factory=dict)
    samples: int = 1
    factors: tuple[Factor, ...] = ()
    description: str = ""

    @property
    def sampled(self) -> tuple[Factor, ...]:
        """The sampled factors, sorted by key (the Latin hypercube's columns)."""
        return tuple(sorted((f for f in self.factors if f.sampled), key=lambda f: f.key))

    @property
    def grid(self) -> tuple[Factor, ...]:
        """The grid factors, sorted by key."""
        return tuple(sorted((f for f in self.factors if not f.sampled), key=lambda f: f.key))

    @property
    def factor_keys(self) -> list[str]:
        """Every factor's dotted key: sampled ones first, then grid ones (both sorted)."""
        return [f.key for f in (*self.sampled, *self.grid)]

    def to_json(self) -> dict:
        """The plan-defining content (what must match when a campaign directory is resumed)."""
        return {"name": self.name, "duration": self.duration, "seed": self.seed, "seeds": self.seeds,
                "plant": self.plant, "samples": self.samples,
                "factors": [f.to_json() for f in (*self.sampled, *self.grid)]}


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run of a campaign.

    ``overrides`` maps each factor's dotted key to this scenario's value; the run's config is
    :func:`scenario_config` of the campaign's base, these overrides and ``seed`` (``run.seed``).
    """

    id: str
    index: int
    draw: int
    grid: int
    rep: int
    seed: int
    duration: float
    plant: str
    overrides: dict

    def task(self, base: dict) -> dict:
        """The picklable task of :func:`yoyo.tools.campaign.engine.run_scenario`."""
        return {"id": self.id, "base": base, "overrides": self.overrides, "seed": self.seed,
                "duration": self.duration, "plant": self.plant, "code": code_version()}


# ----------------------------------------------------------------------------------------------
# Loading and validation


def shipped_specs() -> dict[str, Path]:
    """Name -> path of the specs shipped in ``yoyo/configs/campaigns``."""
    folder = resources.files("yoyo") / "configs" / "campaigns"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".yaml")}


def resolve_spec_path(name_or_path: str | Path) -> Path:
    """A shipped spec's name (``smoke``) or a path (anything with a ``/`` or a ``.yaml``/``.yml``)."""
    text = str(name_or_path)
    if "/" in text or text.endswith((".yaml", ".yml")) or Path(text).is_file():
        return Path(text)
    shipped = shipped_specs()
    if text not in shipped:
        raise SpecError(f"campaign spec {text!r}: no such shipped spec, choose one of "
                        f"{', '.join(sorted(shipped))} or give a path to a .yaml file")
    return shipped[text]


def _num(where: str, v: Any, lo: float | None = None, hi: float | None = None, *,
         lo_open: bool = False, hi_open: bool = False) -> float:
    if isinstance(v, str):
        try:
            v = float(v)          # YAML 1.1 reads 6e-5 as a string
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SpecError(f"{where}: expected a finite number, got {v!r}")
    v = float(v)
    if (lo is not None and (v < lo or (lo_open and v == lo))) or (
            hi is not None and (v > hi or (hi_open and v == hi))):
        left, right = "(" if lo_open else "[", ")" if hi_open else "]"
        lo_s, hi_s = "-inf" if lo is None else f"{lo:g}", "inf" if hi is None else f"{hi:g}"
        raise SpecError(f"{where}: {v:g} is out of range, allowed {left}{lo_s}, {hi_s}{right}")
    return v


def _int(where: str, v: Any, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise SpecError(f"{where}: expected an integer, got {v!r}")
    if v < lo:
        raise SpecError(f"{where}: {v} is out of range, allowed >= {lo}")
    return v


def _pair(where: str, v: Any) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise SpecError(f"{where}: expected a list of 2 numbers, got {v!r}")
    return _num(f"{where}[0]", v[0]), _num(f"{where}[1]", v[1])


def _factor(where: str, key: Any, raw: Any) -> Factor:
    if not isinstance(key, str) or "." not in key:
        raise SpecError(f"{where}: a factor is named by a dotted config key such as "
                        f"model.params.J, got {key!r}")
    if key == "run.seed":
        raise SpecError(f"{where}.run.seed: the seed is not a factor; set `seeds` (repetitions) "
                        f"and `seed` (the root seed)")
    where = f"{where}.{key}"
    kinds = (*SAMPLED, GRID)
    if not isinstance(raw, dict) or len(raw) != 1:
        raise SpecError(f"{where}: expected a mapping with one of {', '.join(kinds)}, got {raw!r}")
    (kind, arg), = raw.items()
    if kind not in kinds:
        raise SpecError(f"{where}: unknown kind {kind!r}, allowed {', '.join(kinds)}")
    where = f"{where}.{kind}"
    if kind == "relative":
        args: tuple = (_num(where, arg, 0.0, 1.0, lo_open=True, hi_open=True),)
    elif kind in ("uniform", "loguniform"):
        lo, hi = _pair(where, arg)
        if not lo < hi:
            raise SpecError(f"{where}: expected [low, high] with low < high, got {arg!r}")
        if kind == "loguniform" and lo <= 0:
            raise SpecError(f"{where}: expected 0 < low < high, got {arg!r}")
        args = (lo, hi)
    elif kind == "normal":
        mean, std = _pair(where, arg)
        if std <= 0:
            raise SpecError(f"{where}: expected [mean, standard deviation > 0], got {arg!r}")
        args = (mean, std)
    else:
        if not isinstance(arg, list) or not arg:
            raise SpecError(f"{where}: expected a non-empty list of values, got {arg!r}")
        if any(isinstance(v, (dict, list)) for v in arg) and not all(isinstance(v, list) for v in arg):
            raise SpecError(f"{where}: expected a list of values (numbers, strings, booleans, null "
                            f"or lists), got {arg!r}")
        dup = [v for i, v in enumerate(arg) if v in arg[:i]]
        if dup:
            raise SpecError(f"{where}: {dup[0]!r} is listed twice")
        args = tuple(arg)
    return Factor(key, kind, args)


def load_spec(name_or_path: str | Path) -> CampaignSpec:
    """Read and validate a campaign spec (a shipped name or a path).

    Raises
    ------
    SpecError
        With a one-line message naming the file, the key and what is allowed. Factor keys and
        values are checked against the config only when the campaign is planned (:func:`plan`).
    """
    path = resolve_spec_path(name_or_path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SpecError(f"{path}: cannot read the campaign spec ({exc.strerror or exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise SpecError(f"{path}: the campaign spec is not valid YAML"
                        f"{f' at line {mark.line + 1}' if mark else ''}") from None
    return parse_spec(data, path)


def parse_spec(data: Any, path: str | Path = "<spec>") -> CampaignSpec:
    """Validate an already-parsed spec mapping (see :func:`load_spec`)."""
    path = Path(path)
    p = f"{path}"
    if not isinstance(data, dict):
        raise SpecError(f"{p}: expected a mapping of spec keys ({', '.join(_KEYS)})")
    unknown = sorted(str(k) for k in set(data) - set(_KEYS))
    if unknown:
        raise SpecError(f"{p}: {unknown[0]}: unknown key, allowed {', '.join(_KEYS)}")
    if "duration" not in data:
        raise SpecError(f"{p}: duration: missing, give the simulated time per scenario [s]")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise SpecError(f"{p}: name: expected a non-empty string, got {name!r}")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise SpecError(f"{p}: description: expected a string, got {desc!r}")
    duration = _num(f"{p}: duration", data["duration"], 0.0, 1e5, lo_open=True)
    seed = _int(f"{p}: seed", data.get("seed", 0), 0)
    seeds = _int(f"{p}: seeds", data.get("seeds", 1), 1)
    plant = data.get("plant", "mujoco")
    if plant not in _PLANTS:
        raise SpecError(f"{p}: plant: {plant!r} is not allowed, choose one of {', '.join(_PLANTS)}")
    config = data.get("config")
    if config is not None:
        if not isinstance(config, str):
            raise SpecError(f"{p}: config: expected a path to a config .yaml, got {config!r}")
        cpath = Path(config)
        config = str(cpath if cpath.is_absolute() else (path.parent / cpath))
    base = data.get("base") or {}
    if not isinstance(base, dict) or not all(isinstance(k, str) for k in base):
        raise SpecError(f"{p}: base: expected a mapping of dotted.key: value, got {base!r}")
    if "run.seed" in base:
        raise SpecError(f"{p}: base.run.seed: the seed derives from `seed`; set that instead")
    raw_factors = data.get("factors") or {}
    if not isinstance(raw_factors, dict):
        raise SpecError(f"{p}: factors: expected a mapping of dotted.key: {{kind: ...}}, "
                        f"got {raw_factors!r}")
    factors = tuple(_factor(f"{p}: factors", k, v) for k, v in raw_factors.items())
    n_sampled = sum(f.sampled for f in factors)
    if n_sampled and "samples" not in data:
        raise SpecError(f"{p}: samples: missing, give the number of Latin-hypercube draws of the "
                        f"{n_sampled} sampled factor(s)")
    if not n_sampled and "samples" in data:
        raise SpecError(f"{p}: samples: given but no factor is sampled ({', '.join(SAMPLED)})")
    samples = _int(f"{p}: samples", data.get("samples", 1), 1)
    return CampaignSpec(name=name, source=str(path), duration=duration, seed=seed, seeds=seeds,
                        plant=plant, config=config, base=dict(base), samples=samples,
                        factors=factors, description=desc)


# ----------------------------------------------------------------------------------------------
# Configs


def base_config(spec: CampaignSpec, config: str | Path | None = None,
                overrides: list[str] | None = None) -> Config:
    """The config every scenario starts from: the spec's (or the given) config file, the
    ``--set`` overrides, then the spec's ``base``."""
    if spec.config is not None and config is not None:
        raise SpecError(f"{spec.source}: config: the spec names a config file, so --config "
                        f"cannot name another")
    cfg = load_config(spec.config if spec.config is not None else config, overrides)
    try:
        return cfg.with_overrides(spec.base) if spec.base else cfg
    except ConfigError as exc:
        raise SpecError(f"{spec.source}: base: {exc}") from None


def flatten(cfg: Config) -> dict:
    """Every key of ``cfg`` as ``{dotted.key: value}`` (JSON types; an empty mapping stays one
    key), such that ``load_config().with_overrides(flatten(cfg)) == cfg``."""
    out: dict = {}

    def walk(prefix: str, node):
        if isinstance(node, dict) and node:
            for k, v in node.items():
                walk(f"{prefix}.{k}" if prefix else k, v)
        else:
            out[prefix] = list(node) if isinstance(node, tuple) else node
    walk("", cfg.to_dict())
    return out


@lru_cache(maxsize=1)
def _defaults() -> Config:
    return load_config(None)


def scenario_config(base: dict, overrides: dict, seed: int) -> Config:
    """The config of one scenario: ``base`` (a :func:`flatten`-ed config), the factor
    ``overrides`` and ``run.seed = seed``, applied on the shipped defaults."""
    return _defaults().with_overrides({**base, **overrides, "run.seed": int(seed)})


def _value_at(cfg: Config, key: str):
    """The value of a dotted key in ``cfg`` (``model.params.<name>`` reads what the model
    believes, i.e. the true value when the key is not set)."""
    parts = key.split(".")
    if parts[:2] == ["model", "params"] and len(parts) == 3:
        return getattr(cfg.model_params, parts[2], None)
    node: Any = cfg.to_dict()
    for part in parts:
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


#: The packages whose source defines what a scenario computes (the code version hashes them):
#: the config layer with its shipped configs, the MuJoCo model, and every layer above.
CODE_PACKAGES = ("yoyo", "yoyo.models", "yoyo.observer", "yoyo.twin", "yoyo.control", "yoyo.tools")
#: The kinds of file hashed: the Python source, the shipped configs (YAML), the MuJoCo model (XML).
CODE_SUFFIXES = (".py", ".yaml", ".xml")
#: Libraries whose version can change the numbers.
CODE_LIBRARIES = ("numpy", "scipy", "mujoco", "numba")


def code_files(roots: dict[str, Path]) -> list[tuple[str, Path]]:
    """Every source file of the packages ``roots`` (package name -> its folder), recursively.

    Returns
    -------
    list of (str, Path)
        Sorted by name; a file's name is its package and its path relative to the package's
        folder (``yoyo.observer/ilo/luenberger.py``), so a file that moves changes its name. Only
        :data:`CODE_SUFFIXES` count (caches such as ``__pycache__`` or numba's ``.nbi``/``.nbc``
        do not). A sub-folder that is itself one of ``roots`` (``yoyo/observer`` in a package
        installed non-editable) is left to its own package: the names do not depend on the install.
    """
    own = {Path(folder).resolve() for folder in roots.values()}
    files: list[tuple[str, Path]] = []
    for pkg, folder in roots.items():
        folder = Path(folder)
        for here, dirs, names in os.walk(folder):
            here = Path(here)
            dirs[:] = [d for d in dirs if d != "__pycache__" and not d.startswith(".")
                       and (here / d).resolve() not in own]
            files += [(f"{pkg}/{(here / n).relative_to(folder).as_posix()}", here / n)
                      for n in names if Path(n).suffix in CODE_SUFFIXES]
    return sorted(files)


def code_digest(roots: dict[str, Path]) -> str:
    """The SHA-256 (hex) of :func:`code_files` of ``roots``: every file's name and content."""
    h = hashlib.sha256()
    for name, f in code_files(roots):
        h.update(name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


@lru_cache(maxsize=1)
def code_version() -> str:
    """A hash of the code a scenario runs: :func:`code_digest` of :data:`CODE_PACKAGES` (every
    source file, wherever it sits in the package), the Python version and the versions of
    :data:`CODE_LIBRARIES`. Same code, same version, whether the package is installed editable
    or not. A conservative hash: a change that cannot move a scenario's numbers (the command
    line, a report) changes it too, so a campaign is never resumed on other code."""
    roots = {pkg: Path(import_module(pkg).__file__).parent for pkg in CODE_PACKAGES}
    libs = []
    for lib in CODE_LIBRARIES:
        try:
            libs.append(f"{lib}={version(lib)}")
        except PackageNotFoundError:
            libs.append(f"{lib}=?")
    h = hashlib.sha256(code_digest(roots).encode())
    h.update(f"python={platform.python_version()};{';'.join(libs)}".encode())
    return h.hexdigest()[:16]


def scenario_id(config: dict, duration: float, plant: str, code: str) -> str:
    """The id of a scenario: 16 hex digits of the SHA-256 of its canonical JSON."""
    canon = json.dumps({"config": config, "duration": float(duration), "plant": plant, "code": code},
                       sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canon.encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------------------------
# Planning


def _draw_values(f: Factor, u: np.ndarray, base_value) -> list[float]:
    """Map the hypercube column u in [0, 1) to the factor's values (scipy.stats inverse CDFs)."""
    from scipy import stats

    if f.kind == "relative":
        if isinstance(base_value, bool) or not isinstance(base_value, (int, float)) or base_value == 0:
            raise SpecError(f"factors.{f.key}.relative: needs a non-zero numeric base value, "
                            f"the base config has {base_value!r}")
        dist = stats.uniform(loc=base_value * (1 - f.args[0]), scale=2 * f.args[0] * base_value)
    elif f.kind == "uniform":
        dist = stats.uniform(loc=f.args[0], scale=f.args[1] - f.args[0])
    elif f.kind == "loguniform":
        dist = stats.loguniform(f.args[0], f.args[1])
    else:
        dist = stats.norm(loc=f.args[0], scale=f.args[1])
    return [float(v) for v in dist.ppf(u)]


def plan(spec: CampaignSpec, base: Config) -> tuple[list[Scenario], dict]:
    """Every scenario of ``spec`` on ``base`` (see :func:`base_config`), and the flattened base.

    Every factor value and every scenario's config is built here, so a bad key or value stops
    the campaign before it starts, with the config's one-line message.

    Returns
    -------
    (list of Scenario, dict)
        The scenarios in draw, grid point, repetition order, and :func:`flatten` of ``base``.
    """
    from scipy.stats import qmc

    where = spec.source
    base_flat = flatten(base)
    children = np.random.SeedSequence(spec.seed).spawn(1 + spec.seeds)
    rep_seeds = [int(c.generate_state(1)[0]) for c in children[1:]]
    sampled, grid = spec.sampled, spec.grid
    columns: dict[str, list] = {}
    if sampled:
        lhs = qmc.LatinHypercube(d=len(sampled), rng=np.random.default_rng(children[0]))
        u = lhs.random(spec.samples)
        for j, f in enumerate(sampled):
            try:
                columns[f.key] = _draw_values(f, u[:, j], _value_at(base, f.key))
            except SpecError as exc:
                raise SpecError(f"{where}: {exc}") from None
    n_draws = spec.samples if sampled else 1
    # every factor value alone, so that an error names the factor
    for f in (*sampled, *grid):
        values = columns[f.key] if f.sampled else f.args
        for v in (values if not f.sampled else (min(values), max(values))):
            try:
                base.with_overrides({f.key: v})
            except ConfigError as exc:
                what = f"value {v!r}" if not f.sampled else \
                    f"draw {v:.6g} of {f.kind} {list(f.args)}"
                raise SpecError(f"{where}: factors.{f.key}: {what}: {exc}") from None
    grid_points = list(itertools.product(*(f.args for f in grid)))
    scenarios = []
    code = code_version()
    idx = 0
    for i in range(n_draws):
        drawn = {f.key: columns[f.key][i] for f in sampled}
        for j, point in enumerate(grid_points):
            overrides = {**drawn, **{f.key: v for f, v in zip(grid, point)}}
            for k, seed in enumerate(rep_seeds):
                try:
                    cfg = scenario_config(base_flat, overrides, seed)
                except ConfigError as exc:
                    shown = ", ".join(f"{key}={v:.6g}" if isinstance(v, float) else f"{key}={v!r}"
                                      for key, v in overrides.items())
                    raise SpecError(f"{where}: factors: scenario {idx} ({shown}): {exc}") from None
                sid = scenario_id(flatten(cfg), spec.duration, spec.plant, code)
                scenarios.append(Scenario(sid, idx, i, j, k, seed, spec.duration, spec.plant,
                                          overrides))
                idx += 1
    return scenarios, base_flat
