"""The FGRN genome (docs/model.md §3, §7): the `fgrn-genome/1` file format, validation,
random genomes and the variation operators.

A genome is an ordered list of genes held as parallel NumPy arrays. Everything
random takes an explicit `numpy.random.Generator`; nothing here touches a global RNG.
"""

from __future__ import annotations

import enum
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from fgrn_warp.errors import ConfigError
from fgrn_warp.fields import shown
from fgrn_warp.files import asset_names, packaged_file, parse_json, parse_yaml, read_text

FORMAT = "fgrn-genome/1"


class GeneType(enum.IntEnum):
    """A gene's type: its code in `Genome.types` and the kernels' tables; its `label`
    is the `type` of a gene in a genome file."""

    REGULATORY = 0
    BEHAVIOURAL = 1
    RECEPTOR = 2
    ENVIRONMENTAL = 3

    @property
    def label(self) -> str:
        return self.name.lower()


# The members under their own names (`genome.REGULATORY`, …), and the labels by code.
REGULATORY = GeneType.REGULATORY
BEHAVIOURAL = GeneType.BEHAVIOURAL
RECEPTOR = GeneType.RECEPTOR
ENVIRONMENTAL = GeneType.ENVIRONMENTAL
TYPE_NAMES = tuple(t.label for t in GeneType)

# The ten "pre-evolved" protein windows of docs/model.md §7.
PRE_EVOLVED_WINDOWS = np.array(
    [
        (-0.738639485, 0.263344218, 0.950590533),
        (0.446195868, 0.075411237, 0.556855983),
        (0.029328288, -0.559617908, 0.571611682),
        (0.372295297, -0.393093661, 0.532761620),
        (0.115878780, -0.599185156, 0.326792199),
        (0.315958129, 0.560350352, 1.319956053),
        (0.056062502, -0.400830103, 0.802072207),
        (-0.334253975, 0.578844569, 0.505890072),
        (-0.036454360, 0.690664388, 0.516281625),
        (0.132541887, 0.698126164, 0.468306528),
    ],
    dtype=np.float64,
)

# The longest genome: the most genes the kernels' merge keys can order (fgrn_warp.fgrn.types),
# checked as a genome is read.
MAX_GENES = 32767

GENE_FIELDS = ("type", "promoter", "coding", "affinity", "conc_threshold")


@dataclass
class Genome:
    """An ordered list of genes as parallel arrays (length L = number of genes)."""

    types: np.ndarray  # int8 (L,), GeneType codes
    promoter: np.ndarray  # float64 (L, 3), window (x, y, z)
    coding: np.ndarray  # float64 (L, 3)
    affinity: np.ndarray  # float64 (L,), AT
    conc_threshold: np.ndarray  # float64 (L,), CT

    def __post_init__(self):
        self.types = np.asarray(self.types, dtype=np.int8).reshape(-1)
        n = self.types.shape[0]
        self.promoter = np.asarray(self.promoter, dtype=np.float64).reshape(n, 3)
        self.coding = np.asarray(self.coding, dtype=np.float64).reshape(n, 3)
        self.affinity = np.asarray(self.affinity, dtype=np.float64).reshape(n)
        self.conc_threshold = np.asarray(self.conc_threshold, dtype=np.float64).reshape(n)

    def __len__(self) -> int:
        return int(self.types.shape[0])

    def count(self, gene_type: GeneType) -> int:
        return int(np.count_nonzero(self.types == gene_type))

    def copy(self) -> Genome:
        return Genome(
            self.types.copy(),
            self.promoter.copy(),
            self.coding.copy(),
            self.affinity.copy(),
            self.conc_threshold.copy(),
        )

    def __eq__(self, other) -> bool:
        if not isinstance(other, Genome):
            return NotImplemented
        return (
            np.array_equal(self.types, other.types)
            and np.array_equal(self.promoter, other.promoter)
            and np.array_equal(self.coding, other.coding)
            and np.array_equal(self.affinity, other.affinity)
            and np.array_equal(self.conc_threshold, other.conc_threshold)
        )

    # ---- the file format -------------------------------------------------------------

    def to_dict(self) -> dict:
        genes = [
            {
                "type": TYPE_NAMES[int(t)],
                "promoter": [float(v) for v in self.promoter[i]],
                "coding": [float(v) for v in self.coding[i]],
                "affinity": float(self.affinity[i]),
                "conc_threshold": float(self.conc_threshold[i]),
            }
            for i, t in enumerate(self.types)
        ]
        return {"format": FORMAT, "genes": genes}

    @classmethod
    def from_dict(cls, data, source: str = "genome", error: type[Exception] = ConfigError) -> Genome:
        """Validate a `fgrn-genome/1` mapping; an `error` (a ConfigError unless the caller
        names its own class, e.g. `RunFolderError`) names the source, gene and field."""
        if not isinstance(data, dict):
            raise error(f"{source}: expected a mapping with 'format' and 'genes', got {type(data).__name__}")
        unknown = set(data) - {"format", "genes"}
        if unknown:
            raise error(f"{source}: unknown top-level field(s) {sorted(unknown)}; allowed: 'format', 'genes'")
        if data.get("format") != FORMAT:
            raise error(f"{source}: field 'format' must be {FORMAT!r}, got {shown(data.get('format'))}")
        genes = data.get("genes")
        if not isinstance(genes, list):
            raise error(f"{source}: field 'genes' must be a list of genes")
        if not genes:
            raise error(f"{source}: field 'genes' is empty; a genome needs at least one gene")
        if len(genes) > MAX_GENES:
            raise error(f"{source}: field 'genes' holds {len(genes)} genes, over the limit of {MAX_GENES} genes")
        n = len(genes)
        types = np.zeros(n, np.int8)
        promoter = np.zeros((n, 3))
        coding = np.zeros((n, 3))
        affinity = np.zeros(n)
        conc = np.zeros(n)
        for i, gene in enumerate(genes):
            where = f"{source}: gene {i}"
            if not isinstance(gene, dict):
                raise error(f"{where}: expected a mapping, got {type(gene).__name__}")
            unknown = set(gene) - set(GENE_FIELDS)
            if unknown:
                raise error(f"{where}: unknown field(s) {sorted(unknown)}; allowed: {', '.join(GENE_FIELDS)}")
            missing = [f for f in GENE_FIELDS if f not in gene]
            if missing:
                raise error(f"{where}: missing field(s) {missing}")
            t = gene["type"]
            if t not in TYPE_NAMES:
                raise error(f"{where}: field 'type' is {shown(t)}; expected one of {', '.join(TYPE_NAMES)}")
            types[i] = TYPE_NAMES.index(t)
            promoter[i] = _triple(gene["promoter"], f"{where}: field 'promoter'", error)
            coding[i] = _triple(gene["coding"], f"{where}: field 'coding'", error)
            affinity[i] = _real(gene["affinity"], f"{where}: field 'affinity'", error)
            conc[i] = _real(gene["conc_threshold"], f"{where}: field 'conc_threshold'", error)
        return cls(types, promoter, coding, affinity, conc)


def _real(value, where: str, error: type[Exception]) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{where} must be a real number, got {shown(value)}")
    if not math.isfinite(value):
        raise error(f"{where} must be finite, got {shown(value)}")
    return float(value)


def _triple(value, where: str, error: type[Exception]) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise error(f"{where} must be a list of 3 reals [x, y, z], got {shown(value)}")
    return [_real(v, f"{where}[{k}]", error) for k, v in enumerate(value)]


def load_genome(path: str | Path) -> Genome:
    """Read a genome from a JSON or YAML file (by suffix; `.json` is parsed as JSON)."""
    return load_genome_record(path)[0]


def genome_path(name_or_path: str | Path) -> Path:
    """A genome, champion or best-of-run file (relative to the current directory), or the
    name of a packaged champion (assets/champions/, e.g. 'quadruped')."""
    path = Path(name_or_path)
    if path.exists() or path.suffix in (".json", ".yaml", ".yml") or path.name != str(name_or_path):
        return path  # a path: reading it says what is wrong with it
    packaged = packaged_file("champions", str(name_or_path))
    if packaged is not None:
        return packaged
    raise ConfigError(
        f"{name_or_path}: no such genome file, and no packaged champion of that name; packaged champions: "
        f"{', '.join(asset_names('champions')) or 'none'} (or give a path to a genome, champion or best.json file)"
    )


def load_genome_record(path: str | Path) -> tuple[Genome, dict | None]:
    """The genome of a genome, champion or best-of-run file (or a packaged champion, by
    name), and the wrapping record (its metadata: robot, trial, FGRN rules …) where there
    is one, else None."""
    path = genome_path(path)
    text = read_text(path, "genome file", ConfigError)
    if path.suffix == ".json":
        data = parse_json(text, path, ConfigError)
    else:
        data = parse_yaml(text, path, ConfigError)
    # Champion and best-of-run files wrap the genome with metadata under "genome".
    record = None
    if isinstance(data, dict) and "genome" in data and data.get("format") != FORMAT:
        record, data = data, data["genome"]
    return Genome.from_dict(data, source=str(path)), record


def save_genome(genome: Genome, path: str | Path) -> None:
    path = Path(path)
    data = genome.to_dict()
    if path.suffix in (".yaml", ".yml"):
        path.write_text(yaml.safe_dump(data, sort_keys=False))
    else:
        path.write_text(json.dumps(data, indent=1) + "\n")


# ---- initial genomes and variation (docs/model.md §7) -----------------------------------------


def composition(n_environmental: int) -> dict[GeneType, int]:
    """Gene counts at birth (Table 1): 1 behavioural, 4 regulatory, 5 receptor, n environmental."""
    return {BEHAVIOURAL: 1, REGULATORY: 4, RECEPTOR: 5, ENVIRONMENTAL: n_environmental}


def random_genome(
    rng: np.random.Generator, n_environmental: int = 9, counts: dict[GeneType, int] | None = None
) -> Genome:
    """A genome at birth: the Table 1 composition in shuffled order, pre-evolved windows,
    AT ~ U(-10000, 10000), CT ~ U(0, 200)."""
    counts = composition(n_environmental) if counts is None else counts
    types = np.concatenate([np.full(n, t, np.int8) for t, n in sorted(counts.items())])
    types = types[rng.permutation(types.shape[0])]
    n = types.shape[0]
    promoter = PRE_EVOLVED_WINDOWS[rng.integers(0, len(PRE_EVOLVED_WINDOWS), n)]
    coding = PRE_EVOLVED_WINDOWS[rng.integers(0, len(PRE_EVOLVED_WINDOWS), n)]
    affinity = rng.uniform(-10000.0, 10000.0, n)
    conc = rng.uniform(0.0, 200.0, n)
    return Genome(types, promoter, coding, affinity, conc)


def mutate(genome: Genome, rng: np.random.Generator, rate: float) -> Genome:
    """Each field independently with probability `rate`, then gene duplication and deletion,
    each with probability `rate` per genome. Returns a new genome."""
    g = genome.copy()
    n = len(g)
    hit = rng.random((n, 3)) < rate
    g.promoter += np.where(hit, rng.uniform(-0.5, 0.5, (n, 3)), 0.0)
    hit = rng.random((n, 3)) < rate
    g.coding += np.where(hit, rng.uniform(-0.5, 0.5, (n, 3)), 0.0)
    hit = rng.random(n) < rate
    g.affinity += np.where(hit, rng.uniform(-16384.0, 16384.0, n), 0.0)
    hit = rng.random(n) < rate
    g.conc_threshold += np.where(hit, rng.uniform(-100.0, 100.0, n), 0.0)
    hit = rng.random(n) < rate
    # A different type, uniformly: shift the code by 1..3 modulo 4.
    shift = rng.integers(1, len(GeneType), n)
    g.types = np.where(hit, (g.types + shift) % len(GeneType), g.types).astype(np.int8)
    if rng.random() < rate:
        src = int(rng.integers(0, len(g)))
        g = _take(g, np.append(np.arange(len(g)), src))
    if rng.random() < rate and len(g) > 1:
        drop = int(rng.integers(0, len(g)))
        g = _take(g, np.delete(np.arange(len(g)), drop))
    return g


def crossover(parent1: Genome, parent2: Genome, rng: np.random.Generator) -> Genome:
    """Genes aligned by index; each field from either parent with probability 1/2; genes
    of parent 1 beyond the shorter length are kept, those of parent 2 dropped."""
    child = parent1.copy()
    n = min(len(parent1), len(parent2))
    take = rng.random(n) < 0.5
    child.types[:n] = np.where(take, parent2.types[:n], parent1.types[:n])
    take = rng.random(n) < 0.5
    child.promoter[:n] = np.where(take[:, None], parent2.promoter[:n], parent1.promoter[:n])
    take = rng.random(n) < 0.5
    child.coding[:n] = np.where(take[:, None], parent2.coding[:n], parent1.coding[:n])
    take = rng.random(n) < 0.5
    child.affinity[:n] = np.where(take, parent2.affinity[:n], parent1.affinity[:n])
    take = rng.random(n) < 0.5
    child.conc_threshold[:n] = np.where(take, parent2.conc_threshold[:n], parent1.conc_threshold[:n])
    return child


def _take(g: Genome, index: np.ndarray) -> Genome:
    return Genome(g.types[index], g.promoter[index], g.coding[index], g.affinity[index], g.conc_threshold[index])
