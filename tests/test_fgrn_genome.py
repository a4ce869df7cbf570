"""The fgrn-genome/1 format, its errors, and the variation operators (docs/model.md §3, §7)."""

import copy
import json

import numpy as np
import pytest

from fgrn_warp.errors import ConfigError
from fgrn_warp.fgrn import genome as G
from fgrn_warp.fgrn.genome import Genome, load_genome, save_genome

GENE = {
    "type": "regulatory",
    "promoter": [0.1, 0.2, 0.3],
    "coding": [0.4, 0.5, 0.6],
    "affinity": -4200.0,
    "conc_threshold": 35.5,
}


def doc(*genes):
    return {"format": "fgrn-genome/1", "genes": [copy.deepcopy(g) for g in genes]}


def test_round_trip_json_and_yaml(tmp_path):
    g = G.random_genome(np.random.default_rng(1))
    for name in ("g.json", "g.yaml"):
        save_genome(g, tmp_path / name)
        assert load_genome(tmp_path / name) == g


def test_wrapped_genome_file(tmp_path):
    (tmp_path / "best.json").write_text(json.dumps({"velocity": 0.02, "genome": doc(GENE)}))
    assert len(load_genome(tmp_path / "best.json")) == 1
    # A champion file has a format of its own beside the genome.
    (tmp_path / "champion.json").write_text(json.dumps({"format": "fgrn-champion/1", "genome": doc(GENE, GENE)}))
    assert len(load_genome(tmp_path / "champion.json")) == 2


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["genes"][1].update(type="enzyme"), "gene 1: field 'type'"),
        (lambda d: d["genes"][1].update(promoter=[0.1, 0.2]), "gene 1: field 'promoter'"),
        (lambda d: d["genes"][0].update(coding=[0.1, 0.2, 0.3, 0.4]), "gene 0: field 'coding'"),
        (lambda d: d["genes"][1].update(affinity=float("nan")), "gene 1: field 'affinity' must be finite"),
        (lambda d: d["genes"][1].update(conc_threshold=float("inf")), "gene 1: field 'conc_threshold'"),
        (lambda d: d["genes"][0]["promoter"].__setitem__(2, "x"), "gene 0: field 'promoter'[2]"),
        (lambda d: d["genes"][1].update(affinity=True), "gene 1: field 'affinity' must be a real"),
        (lambda d: d["genes"][1].pop("coding"), "gene 1: missing field(s) ['coding']"),
        (lambda d: d["genes"][1].update(colour=3), "gene 1: unknown field(s) ['colour']"),
        (lambda d: d["genes"].clear(), "'genes' is empty"),
        (lambda d: d.update(format="fgrn-genome/2"), "field 'format'"),
        (lambda d: d.update(genes={"a": 1}), "'genes' must be a list"),
        (lambda d: d.update(extra=1), "unknown top-level field"),
        (lambda d: d["genes"].__setitem__(1, 5), "gene 1: expected a mapping"),
    ],
)
def test_every_genome_error_names_gene_and_field(tmp_path, mutate, message):
    d = doc(GENE, GENE)
    mutate(d)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d))
    with pytest.raises(ConfigError) as err:
        load_genome(path)
    assert str(path) in str(err.value) and message in str(err.value)


def test_unreadable_and_unparsable_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_genome(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_genome(tmp_path / "bad.json")
    (tmp_path / "bad.yaml").write_text("genes: [a: b: c")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_genome(tmp_path / "bad.yaml")


def test_random_genome_follows_table_1():
    rng = np.random.default_rng(7)
    for n_env in (9, 10):
        g = G.random_genome(rng, n_environmental=n_env)
        assert [g.count(t) for t in range(4)] == [4, 1, 5, n_env]
        windows = {tuple(w) for w in G.PRE_EVOLVED_WINDOWS}
        assert all(tuple(w) in windows for w in np.vstack([g.promoter, g.coding]))
        assert np.all(np.abs(g.affinity) <= 10000) and np.all((g.conc_threshold >= 0) & (g.conc_threshold <= 200))
    orders = {tuple(G.random_genome(rng).types) for _ in range(20)}
    assert len(orders) > 1  # the order is shuffled


def test_random_and_variation_use_only_the_given_generator():
    a = G.random_genome(np.random.default_rng(3))
    np.random.seed(0)
    b = G.random_genome(np.random.default_rng(3))
    assert a == b
    assert G.mutate(a, np.random.default_rng(5), 0.5) == G.mutate(a, np.random.default_rng(5), 0.5)


def test_mutation_rates_and_ranges():
    rng = np.random.default_rng(11)
    parent = G.random_genome(rng)
    changed_fields, trials, size_changes = 0, 400, 0
    for _ in range(trials):
        child = G.mutate(parent, rng, 0.01)
        if len(child) != len(parent):
            size_changes += 1
            continue
        d = np.abs(child.promoter - parent.promoter)
        assert np.all(d <= 0.5)
        assert np.all(np.abs(child.affinity - parent.affinity) <= 16384)
        assert np.all(np.abs(child.conc_threshold - parent.conc_threshold) <= 100)
        changed = child.types != parent.types
        assert np.all(child.types[changed] != parent.types[changed])
        changed_fields += int(
            (d > 0).sum()
            + (child.coding != parent.coding).sum()
            + changed.sum()
            + (child.affinity != parent.affinity).sum()
            + (child.conc_threshold != parent.conc_threshold).sum()
        )
    fields = len(parent) * (3 + 3 + 1 + 1 + 1)
    rate = changed_fields / (fields * (trials - size_changes))
    assert 0.006 < rate < 0.014
    assert 0 < size_changes < 30  # duplication and deletion at 1 % each


def test_mutation_duplicates_and_deletes_but_never_the_last_gene():
    rng = np.random.default_rng(2)
    one = Genome.from_dict(doc(GENE))
    # At rate 1 both happen every time: one gene duplicated, then one deleted.
    assert {len(G.mutate(one, rng, 1.0)) for _ in range(50)} == {1}
    # At rate 1/2 all four cases come up: the length 2 only by a duplication alone, and
    # a deletion alone never removes the last gene (length 0 would be in the set).
    assert {len(G.mutate(one, rng, 0.5)) for _ in range(200)} == {1, 2}
    # A longer genome: a deletion alone shortens it by one.
    g = G.random_genome(np.random.default_rng(5))
    assert {len(G.mutate(g, rng, 0.5)) - len(g) for _ in range(200)} == {-1, 0, 1}
    g = G.random_genome(rng)
    grown = G.mutate(g, np.random.default_rng(0), 0.0)
    assert grown == g


def test_crossover_aligns_by_index_and_keeps_parent1_tail():
    rng = np.random.default_rng(4)
    p1, p2 = G.random_genome(rng), G.random_genome(rng, n_environmental=3)
    child = G.crossover(p1, p2, rng)
    n = len(p2)
    assert len(child) == len(p1)
    assert child.promoter[n:].tolist() == p1.promoter[n:].tolist()
    from_p1 = np.all(child.promoter[:n] == p1.promoter[:n], axis=1)
    from_p2 = np.all(child.promoter[:n] == p2.promoter[:n], axis=1)
    assert np.all(from_p1 | from_p2) and from_p2.any() and from_p1.any()
    short = G.crossover(p2, p1, rng)
    assert len(short) == len(p2)
